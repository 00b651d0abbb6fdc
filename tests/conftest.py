"""Shared fixtures: restore the process-wide registries and plugin state after a test."""

from __future__ import annotations

import pytest

from revlight.testing import restored_registries


@pytest.fixture
def isolated_registries():
    """Let a test register into the global registries and load fake plugins, then undo it
    (the fake plugin packages, ``fakeplug*``, are imported anew by the next test)."""
    with restored_registries(forget_modules=("fakeplug",)) as registries:
        yield registries
