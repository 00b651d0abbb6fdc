"""A config group's option as ``python -m revlight group=option`` composes it, through
Hydra's compose API over revlight's search path (plugins' ``conf/`` folders included)."""

from __future__ import annotations

import copy
import functools
from typing import Any

from omegaconf import OmegaConf

from revlight import plugins
from revlight._hydra import CONFIG_NAME, composing


def compose_option(group: str, option: str, debug: str | None = None) -> dict[str, Any]:
    """Option ``option`` of config group ``group`` as ``python -m revlight group=option``
    composes it (its defaults list included), from revlight's configs or a plugin's ``conf/``;
    interpolations are kept, to resolve in the config the option joins. With ``debug``
    (``tiny``), as ``debug=<debug>`` shrinks it.

    Raises:
        ValueError: no such option, with the options there are.
    """
    dirs = tuple(str(conf) for _, conf in plugins.conf_dirs())
    return copy.deepcopy(_composed(group, option, dirs, debug))


@functools.lru_cache(maxsize=None)
def _composed(group: str, option: str, plugin_dirs: tuple[str, ...],
              debug: str | None) -> dict[str, Any]:
    """:func:`compose_option`, once per search path (``plugin_dirs``: the plugins' folders)."""
    from hydra import compose
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException

    overrides = [f"{group}={option}", *([f"debug={debug}"] if debug else [])]
    with composing():
        try:
            cfg = compose(config_name=CONFIG_NAME, overrides=overrides)
        except HydraException as exc:
            options = GlobalHydra.instance().config_loader().get_group_options(group)
            if option not in options:
                raise ValueError(f"no {group} config '{option}'; there are: "
                                 f"{', '.join(options)}") from exc
            raise ValueError(f"{group}={option}: {exc}") from exc
    return OmegaConf.to_container(OmegaConf.select(cfg, group.replace("/", ".")), resolve=False)
