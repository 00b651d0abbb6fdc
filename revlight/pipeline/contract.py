"""The stage contract: what a pipeline stage reads, writes, caches, and when it runs.

A stage is a :class:`Stage` registered in the ``stage`` registry under its name, like a
matcher or a backbone (``revlight.register("stage", "inpaint", Stage(...))``); its task is a
registered ``task`` with a ``conf/task/<task>.yaml`` of its own settings. Conditions are
typed values (:class:`Supervised`, :class:`Setting`), checked against the configs when the
pipeline wires its stages.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Protocol, runtime_checkable

from omegaconf import OmegaConf

from revlight.registry import Contract, instance_of


@runtime_checkable
class Condition(Protocol):
    """When an input is wired or a choice made: ``holds(pipeline_task, stage_cfg)``, the
    pipeline's own task settings (``task.supervision``) and the stage's config."""

    def holds(self, pipeline_task: Any, stage_cfg: Any) -> bool: ...


@dataclasses.dataclass(frozen=True, init=False)
class Supervised:
    """Holds where the pipeline's ``task.supervision`` is one of ``names``."""

    names: tuple[str, ...]

    def __init__(self, *names: str) -> None:
        object.__setattr__(self, "names", tuple(names))

    def holds(self, pipeline_task: Any, stage_cfg: Any) -> bool:
        return str(OmegaConf.select(pipeline_task, "supervision")) in self.names

    def __str__(self) -> str:
        return f"task.supervision in {list(self.names)}"


@dataclasses.dataclass(frozen=True)
class Setting:
    """Holds where the stage's config has ``value`` at ``key`` (``Setting("task.views",
    "authors")``; a key absent from the config reads None)."""

    key: str
    value: Any

    def holds(self, pipeline_task: Any, stage_cfg: Any) -> bool:
        return OmegaConf.select(stage_cfg, self.key) == self.value

    def __str__(self) -> str:
        return f"{self.key}={self.value}"


def holds(when: Condition | None, pipeline_task: Any, stage_cfg: Any) -> bool:
    """Whether a condition holds (None: always)."""
    return True if when is None else bool(when.holds(pipeline_task, stage_cfg))


@dataclasses.dataclass(frozen=True)
class Output:
    """A file or folder a stage writes in its folder.

    Attributes:
        path: its path inside the stage's folder.
        switch: the stage's config key that turns it on (``task.right``), set true by the
            pipeline when a later stage reads it; None: always written.
    """

    path: str
    switch: str | None = None


@dataclasses.dataclass(frozen=True)
class Input:
    """An earlier stage's output, given to a stage as the value of one of its config keys.

    Attributes:
        key: the config key set to the output's path (``proxies``, ``ckpt``,
            ``task.proxies_right``); null where the input is not wired.
        stage: the earlier stage that writes it.
        output: its path in that stage's folder (one of that stage's ``outputs``).
        when: the condition under which it is wired (None: always).
    """

    key: str
    stage: str
    output: str
    when: Condition | None = None


@dataclasses.dataclass(frozen=True)
class Choice:
    """A config group option a stage runs with instead of the pipeline's, under a condition;
    the group then joins the keys the stage's key hashes."""

    group: str
    option: str
    when: Condition | None = None


@dataclasses.dataclass(frozen=True)
class Labels:
    """Disparity labels a stage writes that a learning stage can train on: the supervision
    ``task.supervision=<name>`` (``consensus``, ``proxies``, a plugin's).

    Attributes:
        name: the supervision's name.
        left: the output holding the left-view labels (a folder of 16-bit PNGs).
        right: the output holding the right-view labels (for flip-and-swap), or None.
    """

    name: str
    left: str
    right: str | None = None


@dataclasses.dataclass(frozen=True)
class Stage:
    """A stage of the pipeline.

    Attributes:
        task: the registered task it runs, with that task's own settings (``task=<task>``).
        order: its place in the data flow; stages run by increasing order, and a stage reads
            only stages of a lower order. The built-ins: proxies 10, train_mcn 20, distill 30,
            train_stereo 40, test_proxies 50, test_distill 60, evaluate 70.
        reads: the top-level config keys its cache key hashes, besides ``task``, the groups
            of its choices and the keys of the stages it reads from.
        inputs: the earlier stages' outputs it is given.
        outputs: what it writes in its folder.
        choices: config group options it runs with, under conditions.
        clears: top-level keys set to null (paths the pipeline's own config may hold that the
            task would read instead of its inputs).
        data_from: a top-level key naming a ``data`` option that replaces ``data`` where set
            (``test_data``), the stage's ``task.settings`` ``data`` part then left out.
        train_frames: whether it reads only the first ``schedule.train_frames`` frames of the
            dataset (where the schedule sets it and ``data.limit`` does not).
        scored: the row its result names in the final table where it is scored against ground
            truth (None: no row).
        needs_gt: its data must have ground truth (the pipeline stops before any stage runs
            when it has none).
        labels: the supervision its outputs provide (None: none).
        learns: it is given the labels of the supervision ``task.supervision`` names, as
            ``proxies`` (and ``task.proxies_right`` where they have a right view), from the
            stage that writes them (train_stereo).
    """

    task: str
    order: float
    reads: tuple[str, ...]
    inputs: tuple[Input, ...] = ()
    outputs: tuple[Output, ...] = ()
    choices: tuple[Choice, ...] = ()
    clears: tuple[str, ...] = ()
    data_from: str | None = None
    train_frames: bool = False
    scored: str | None = None
    needs_gt: bool = False
    labels: Labels | None = None
    learns: bool = False

    def output(self, path: str) -> Output:
        for output in self.outputs:
            if output.path == path:
                return output
        raise KeyError(f"stage of task {self.task} writes no {path}")

    def __post_init__(self) -> None:
        written = {o.path for o in self.outputs}
        for given in (*self.inputs, *self.choices):
            if given.when is not None and not isinstance(given.when, Condition):
                raise TypeError(f"stage of task {self.task}: a condition is a Supervised or "
                                f"Setting (anything with holds(pipeline_task, stage_cfg)), "
                                f"not {given.when!r}")
        if self.labels is not None:
            missing = [p for p in (self.labels.left, self.labels.right)
                       if p is not None and p not in written]
            if missing:
                raise ValueError(f"stage of task {self.task}: its labels {missing} are not "
                                 f"among its outputs {sorted(written)}")


#: The contract of the ``stage`` kind, checked on every registered stage the pipeline reads.
CONTRACT = Contract(
    "a revlight.pipeline.Stage (task, order, reads, inputs, outputs, ...), registered as "
    "the stage's name; run by task=pipeline when task.stages lists it.",
    instance_of("revlight.pipeline.contract:Stage"),
    "a revlight.pipeline.Stage",
)
