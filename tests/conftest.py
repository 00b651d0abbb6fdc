"""Shared fixtures: the test kit's, as a plugin's tests use them (``isolated_registries``
restores the process-wide registries and plugin state after a test, and forgets the fake
plugin packages a test wrote and loaded, so the next test imports them anew)."""

from __future__ import annotations

from revlight.testing import isolated_registries  # noqa: F401
