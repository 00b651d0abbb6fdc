"""Hydra glue: where revlight's configs are, plugin ``conf/`` folders on the search path, and
Hydra's compose API over them from anywhere, a running app included."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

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
    """Make Hydra search every plugin's ``conf/`` folder after revlight's own configs."""
    Plugins.instance().register(RevlightSearchPath)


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
