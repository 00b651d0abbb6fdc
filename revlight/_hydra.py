"""Hydra glue: plugin ``conf/`` folders join the config search path."""

from __future__ import annotations

from hydra.core.config_search_path import ConfigSearchPath
from hydra.core.plugins import Plugins
from hydra.plugins.search_path_plugin import SearchPathPlugin

from revlight import plugins


class RevlightSearchPath(SearchPathPlugin):
    """Appends each revlight plugin's ``conf/`` folder, so ``matcher=<its option>`` works."""

    def manipulate_search_path(self, search_path: ConfigSearchPath) -> None:
        for package, conf in plugins.conf_dirs():
            search_path.append(provider=f"revlight-plugin:{package}", path=f"file://{conf}")


def install_search_path() -> None:
    """Make Hydra search every plugin's ``conf/`` folder after revlight's own configs."""
    Plugins.instance().register(RevlightSearchPath)
