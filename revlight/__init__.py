"""revlight: self-supervised deep stereo from traditional matching and monocular distillation.

The public API (see docs/architecture.md and docs/plugins.md)::

    import revlight
    disparity = revlight.predict("left.png", "right.png", model="psmnet_kitti")  # H x W array
    revlight.available("matcher")
    matcher = revlight.build("matcher", "opencv_sgbm", max_disp=64)
    matching = matcher(left, right)          # revlight.Matching

    @revlight.register("matcher", "sad")
    class SAD(revlight.Matcher):
        def cost_volume(self, left, right): ...
"""

from __future__ import annotations

from typing import Any

from revlight.registry import (
    KINDS,
    ArgumentError,
    ContractError,
    RegistryError,
    available,
    build,
    build_from_config,
    describe,
    register,
    registry,
)

# The plugin loader installs itself in the registries: they load the installed plugins on
# their first lookup (REVLIGHT_NO_PLUGINS=1 turns that off).
from revlight import plugins as _plugins  # noqa: E402,F401

__version__ = "0.1.0"

__all__ = [
    "KINDS",
    "ArgumentError",
    "ContractError",
    "Matcher",
    "Matching",
    "RegistryError",
    "accepts_arrays",
    "as_image",
    "available",
    "build",
    "build_from_config",
    "compose",
    "describe",
    "load_backbone",
    "predict",
    "register",
    "registry",
    "build_cost_volume",
    "check_pair",
    "winner_take_all",
]

# Heavy names (torch, Hydra) are imported on first use, so `import revlight` stays light.
_LAZY = {
    "Matcher": "revlight.matching.base",
    "Matching": "revlight.matching.base",
    "winner_take_all": "revlight.matching.base",
    "build_cost_volume": "revlight.matching.base",
    "check_pair": "revlight.matching.base",
    "as_image": "revlight.matching.base",
    "accepts_arrays": "revlight.matching.base",
    "predict": "revlight.inference",
    "compose": "revlight.app",
    "load_backbone": "revlight.backbones.loading",
}


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | set(_SUBMODULES))


#: Submodules reachable as attributes without their own import (``revlight.viz``).
_SUBMODULES = ("viz",)


def __getattr__(name: str) -> Any:
    if name in _SUBMODULES:
        import importlib

        return importlib.import_module(f"revlight.{name}")
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'revlight' has no attribute '{name}'")
