"""Shared fixtures: the test kit's, as a plugin's tests use them (``isolated_registries``
restores the process-wide registries and plugin state after a test, and forgets the fake
plugin packages a test wrote and loaded, so the next test imports them anew; ``synth_root``
is the tiny synthetic dataset ``debug=tiny`` reads, written once per session)."""

from __future__ import annotations

from revlight.testing import isolated_registries, synth_root  # noqa: F401

import os

import pytest


def pytest_collection_modifyitems(config, items):
    """Tests marked ``slow`` (minutes each: ONNX export at KITTI sizes) run with
    ``REVLIGHT_SLOW=1`` only."""
    if os.environ.get("REVLIGHT_SLOW") == "1":
        return
    skip = pytest.mark.skip(reason="slow: REVLIGHT_SLOW=1 pytest -m slow runs it")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)
