"""Shared fixtures: restore the process-wide registries and plugin state after a test."""

from __future__ import annotations

import sys

import pytest

from revlight import plugins
from revlight.registry import REGISTRIES


@pytest.fixture
def isolated_registries():
    """Let a test register into the global registries and load fake plugins, then undo it."""
    plugins.autoload()  # the installed plugins, so the snapshot holds them
    saved = {kind: reg.snapshot() for kind, reg in REGISTRIES.items()}
    saved_plugins = list(plugins._state.plugins)
    saved_modules = set(sys.modules)
    yield REGISTRIES
    for kind, reg in REGISTRIES.items():
        reg.restore(saved[kind])
    plugins._state.plugins[:] = saved_plugins
    plugins._state.loaded = True
    for name in set(sys.modules) - saved_modules:
        if name.startswith("fakeplug"):
            del sys.modules[name]
