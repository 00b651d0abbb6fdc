"""docs/backbones.md: its example backbone, run from the page itself, registers, honours the
contract and trains through task=train_stereo."""

from __future__ import annotations

import re
import subprocess
import sys

from helpers import ROOT

DOC = ROOT / "docs" / "backbones.md"


def test_the_example_runs_as_written(tmp_path):
    (block,) = re.findall(r"^```python\n(.*?)^```", DOC.read_text(), re.M | re.S)
    (tmp_path / "example.py").write_text(block)
    done = subprocess.run([sys.executable, "example.py"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.strip().splitlines()
    assert lines[0] == "[(1, 1, 32, 64), (1, 1, 32, 64)]" and lines[1] == "[(1, 1, 32, 64)]"
    assert lines[-1].startswith("trained 2 steps; checkpoint out/tiny/checkpoints/last.ckpt")
    assert (tmp_path / "out" / "tiny" / "checkpoints" / "last.ckpt").is_file()
