"""The import rule of docs/architecture.md: core -> components -> tasks -> app, one way.

Every ``import`` of every module of the package is read from its source, at module level and
inside functions alike (an import put inside a function to hide a circle still counts), and
resolved to the package's module it names. The test finds no circle among them, and no
import that goes against the layers below.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import revlight

PACKAGE = Path(revlight.__file__).resolve().parent

#: The rooms of the package from the bottom up. A module belongs to the room of its longest
#: prefix here. A module imports from its own room, or from a room of a lower rank; rooms of
#: one rank are peers and import nothing of each other (the tasks: each reads the task
#: helpers, never another task).
LAYERS: dict[str, dict[str, float]] = {
    "core": {
        "revlight.native": 0.0,
        "revlight.data.io": 0.1,
        "revlight.data.batch": 0.1,
        "revlight.tables": 0.1,
        "revlight.metrics": 0.2,
        "revlight.viz": 0.2,
        "revlight.checkpoints": 0.2,
        "revlight.catalog": 0.3,
        "revlight.registry": 0.4,
        "revlight.plugins": 0.5,
        "revlight": 0.6,  # the package's facade: the registry's API, the rest lazily
        "revlight.conf": 0.6,
    },
    "components": {
        # what the trainings share, then the components in data-flow order
        "revlight.losses": 1.0,
        "revlight.optim": 1.0,
        "revlight.loggers": 1.0,
        "revlight.callbacks": 1.1,
        "revlight.data": 1.2,
        "revlight.matching": 1.3,
        "revlight.filters": 1.4,
        "revlight.proxies": 1.5,
        "revlight.completion": 1.6,
        "revlight.consensus": 1.7,
        "revlight.backbones": 1.8,
        "revlight.inference": 1.85,  # revlight.predict: a network's map for a pair
        "revlight.testing": 1.9,  # the test kit: checks of every kind, above all of them
    },
    "tasks": {
        "revlight.tasks": 2.0,  # the package and its helpers: common, frames, trainers, folder_scoring
        "revlight.tasks.common": 2.0,
        "revlight.tasks.claim": 2.05,  # an output folder's lock and settings record
        "revlight.tasks.trainers": 2.1,
        "revlight.tasks.frames": 2.2,
        "revlight.tasks.folder_scoring": 2.3,
        **{f"revlight.tasks.{name}": 2.5 for name in (
            "list", "synth", "check_data", "proxies", "train_mcn", "distill", "train_stereo",
            "predict", "evaluate", "export", "report")},
    },
    "app": {
        "revlight._hydra": 3.0,  # plugins' conf/ folders on Hydra's search path
        "revlight.pipeline": 3.05,  # the stages: runs the other tasks by name, composes their settings
        "revlight.app": 3.1,  # compose a config, run a task by name
        "revlight.experiments": 3.2,  # the experiments' table, from their composed configs
        "revlight.__main__": 3.3,
    },
}
ROOMS = {room: rank for layer in LAYERS.values() for room, rank in layer.items()}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}
# conf/ installs as revlight.conf; in a source checkout it sits beside the package
MODULES.setdefault("revlight.conf", PACKAGE.parent / "conf" / "__init__.py")


def imports_of(name: str) -> dict[str, int]:
    """The package's modules that module ``name`` imports -> the line of the first import."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: dict[str, int] = {}

    def add(target: str, line: int) -> None:
        if target == "revlight" or target.startswith("revlight."):
            while target not in MODULES:  # an attribute of a module: the module
                target = target.rpartition(".")[0]
            found.setdefault(target, line)

    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name, node.lineno)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            for alias in node.names:  # ``from pkg import submodule`` imports the submodule
                full = f"{source}.{alias.name}"
                add(full if full in MODULES else source, node.lineno)
    found.pop(name, None)
    return found


GRAPH = {name: imports_of(name) for name in MODULES}


def room_of(name: str) -> str:
    prefix = name
    while prefix not in ROOMS:
        if "." not in prefix:
            raise KeyError(name)
        prefix = prefix.rpartition(".")[0]
    return prefix


def test_every_module_has_a_room():
    homeless = []
    for name in MODULES:
        try:
            room_of(name)
        except KeyError:
            homeless.append(name)
    assert not homeless, f"modules in no layer of tests/test_imports.py: {homeless}"


def against_the_rule(source: str, target: str) -> bool:
    """Whether module ``source`` importing module ``target`` breaks the layers."""
    room, other = room_of(source), room_of(target)
    if other == room:
        return False
    if target.startswith(source + "."):  # a package's __init__ may import its submodules
        return False
    return ROOMS[other] >= ROOMS[room]


def test_imports_go_one_way():
    wrong = []
    for source, targets in GRAPH.items():
        room = room_of(source)
        for target, line in targets.items():
            other = room_of(target)
            if against_the_rule(source, target):
                wrong.append(f"{MODULES[source].relative_to(PACKAGE.parent)}:{line} "
                             f"imports {target} ({other}, rank {ROOMS[other]}) from {room} "
                             f"(rank {ROOMS[room]})")
    assert not wrong, "imports against the layers:\n" + "\n".join(wrong)


def test_no_circle():
    # child -> parent package edges are implicit in Python and not in GRAPH; a cycle among
    # the written imports is what makes a module half-initialised when another reads it.
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(name: str) -> list[str] | None:
        state[name] = 1
        stack.append(name)
        for target in sorted(GRAPH[name]):
            if state.get(target) == 1:
                return stack[stack.index(target):] + [target]
            if state.get(target) is None:
                cycle = visit(target)
                if cycle:
                    return cycle
        stack.pop()
        state[name] = 2
        return None

    for name in sorted(GRAPH):
        if name not in state:
            cycle = visit(name)
            assert cycle is None, "import circle: " + " -> ".join(cycle)


@pytest.mark.parametrize("source, target, wrong", [
    ("revlight.registry", "revlight.plugins", True),  # the core imports no higher layer
    ("revlight.backbones.module", "revlight.tasks.trainers", True),  # a component, a task
    ("revlight.completion.module", "revlight.consensus", True),  # the next stage
    ("revlight.tasks.distill", "revlight.tasks.evaluate", True),  # a task, a peer task
    ("revlight.tasks.distill", "revlight.tasks.folder_scoring", False),  # a task, the task helpers
    ("revlight.consensus", "revlight.completion.inputs", False),  # the stage before
    ("revlight.matching.bm", "revlight.matching.census", False),  # its own room
    ("revlight.pipeline.task", "revlight.tasks.train_mcn", False),  # the pipeline, a task
    ("revlight.pipeline.task", "revlight.app", True),  # the pipeline runs tasks without the app
])
def test_the_rule(source, target, wrong):
    assert against_the_rule(source, target) is wrong
