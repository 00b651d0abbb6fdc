"""Helpers for tests that install packages into a private folder and run them there, and for
the tests that run a documentation page's commands."""

from __future__ import annotations

import os
import re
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


def skip_without_native(native: bool | str = True) -> None:
    """Skip the calling test when it asks for revlight's native kernels and none build here."""
    if native is True:
        import pytest

        from revlight import native as kernels

        if kernels.library() is None:
            pytest.skip(f"no native kernels here: {kernels.failure()}")


def section(text: str, heading: str) -> str:
    """The text under ``## <heading>`` up to the next ``## ``."""
    start = text.index(f"\n## {heading}\n")
    end = text.find("\n## ", start + 1)
    return text[start:end if end > 0 else len(text)]


def commands(text: str) -> list[str]:
    """The command lines of the fenced bash blocks, continuation lines joined."""
    lines = []
    for block in re.findall(r"```bash\n(.*?)```", text, re.S):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.split("  #")[0].strip()  # a trailing comment
            if line and not line.startswith("#"):
                lines.append(line)
    return lines
