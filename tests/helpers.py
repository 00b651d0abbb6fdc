"""Helpers for tests that install packages into a private folder and run them there."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def pip(*args: str) -> subprocess.CompletedProcess:
    """Run pip offline-friendly: no dependencies, no build isolation (setuptools is a dev dep)."""
    result = subprocess.run(
        [sys.executable, "-m", "pip", *args, "--no-deps", "--no-build-isolation",
         "--disable-pip-version-check", "-q"],
        capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return result


def run_python(args: list[str], site: Path, cwd: Path) -> subprocess.CompletedProcess:
    """Run ``python args`` with ``site`` first on the import path."""
    env = {**os.environ, "PYTHONPATH": str(site)}
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=cwd,
                          env=env, timeout=180)
