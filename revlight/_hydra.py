"""Hydra glue: where revlight's configs are, plugin ``conf/`` folders on the search path, and
Hydra's compose API over them from anywhere, a running app included."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence
from typing import Any

from hydra.core.config_search_path import ConfigSearchPath
from hydra.core.plugins import Plugins
from hydra.plugins.search_path_plugin import SearchPathPlugin

from revlight import plugins

CONFIG_MODULE = "revlight.conf"  # the top-level conf/ folder, installed as this package
CONFIG_NAME = "config"
VERSION_BASE = "1.3"


class RevlightSearchPath(SearchPathPlugin):
    """Appends each revlight plugin's ``conf/`` folder, so ``matcher=<its option>`` works."""

    def manipulate_search_path(self, search_path: ConfigSearchPath) -> None:
        for package, conf in plugins.conf_dirs():
            search_path.append(provider=f"revlight-plugin:{package}", path=f"file://{conf}")


def install_search_path() -> None:
    """Make Hydra search every plugin's ``conf/`` folder after revlight's own configs, and
    install the resolvers its run folders use."""
    Plugins.instance().register(RevlightSearchPath)
    install_resolvers()


#: Tasks that write nothing: no run folder, no ``.hydra`` record, no log file.
WRITES_NOTHING = ("list",)


def run_dir(task: str, overrides: Sequence[Any], default: str) -> str:
    """``hydra.run.dir``: the ``output_dir=X`` of the command line, so the run's record
    (``.hydra/``) and log go beside its outputs; else ``default``; ``.`` for a task that writes
    nothing (``task=list``)."""
    if task in WRITES_NOTHING:
        return "."
    for item in reversed([str(o) for o in overrides]):
        key, sep, value = item.partition("=")
        if sep and key.lstrip("+~") == "output_dir" and value.strip("'\"") not in ("", "null"):
            return value.strip("'\"")
    return default


def record_dir(task: str) -> str | None:
    """``hydra.output_subdir``: the run's config and overrides, none for ``task=list``."""
    return None if task in WRITES_NOTHING else ".hydra"


def log_handlers(task: str) -> list[str]:
    """The root logger's handlers: the console, and the run folder's log file unless the task
    writes nothing."""
    return ["console"] if task in WRITES_NOTHING else ["console", "file"]


def install_resolvers() -> None:
    """``revlight.run_dir``, ``revlight.record_dir``, ``revlight.log_handlers`` (the run
    folder's, read by ``conf/config.yaml``'s ``hydra`` block)."""
    from omegaconf import OmegaConf

    for name, function in (("revlight.run_dir", run_dir), ("revlight.record_dir", record_dir),
                           ("revlight.log_handlers", log_handlers)):
        if not OmegaConf.has_resolver(name):
            OmegaConf.register_new_resolver(name, function)


@contextlib.contextmanager
def composing() -> Iterator[None]:
    """Hydra initialised over revlight's search path, for ``hydra.compose`` (the public
    compose API) inside the block: from a script, a test, or a task of a running app (the
    pipeline composing its stages' task settings), whose own Hydra is set aside for the
    block and restored after it, so the run's Hydra config is untouched."""
    from hydra import initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    install_search_path()
    held = GlobalHydra.instance()
    running = held.hydra if held.is_initialized() else None
    held.clear()
    try:
        with initialize_config_module(config_module=CONFIG_MODULE, version_base=VERSION_BASE):
            yield
    finally:
        GlobalHydra.instance().clear()
        if running is not None:
            GlobalHydra.instance().initialize(running)


def _named_choices(overrides: Sequence[str]) -> list[tuple[str, str]]:
    """The ``group=option`` pairs of a command line (sweeps' comma lists and ``[a,b]`` lists
    split), leaving out keys with dots, Hydra's own groups and values that are not names."""
    import re

    pairs = []
    for item in overrides:
        if item.startswith("-") or "=" not in item:
            continue
        key, value = item.split("=", 1)
        key = key.lstrip("+~")
        if not key or "." in key or key.startswith("hydra") or "(" in value or "$" in value:
            continue
        for option in value.strip("[]").split(","):
            option = option.strip().strip("'\"")
            if option and option != "null" and re.fullmatch(r"[\w/-]+", option):
                pairs.append((key, option))
    return pairs


def unknown_choice(overrides: Sequence[str]) -> str | None:
    """One line for the first ``group=option`` of ``overrides`` whose option the group does not
    have (``+experiment=psmnet_mcn_bmv``): what the group holds, the closest names, and how to
    list them all; None when every one exists (or names no config group)."""
    import difflib

    pairs = _named_choices(overrides)
    if not pairs:
        return None
    from hydra.core.global_hydra import GlobalHydra

    with composing():
        loader = GlobalHydra.instance().config_loader()
        for group, option in pairs:
            options = loader.get_group_options(group)
            if not options or option in options:
                continue
            close = difflib.get_close_matches(option, options, n=3, cutoff=0.6)
            hint = (f"did you mean {' or '.join(close)}?" if close else
                    f"its options: {', '.join(options[:12])}"
                    f"{f' ... and {len(options) - 12} more' if len(options) > 12 else ''}")
            return (f"no {group} option '{option}' (conf/{group}/ and the plugins'): {hint} "
                    f"(python -m revlight --help lists every group's options)")
    return None
