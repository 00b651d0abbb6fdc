"""benchmarks/device.py, the accelerator check: its CPU path at toy sizes runs every row."""

from __future__ import annotations

import json
import math
import subprocess
import sys

from helpers import ROOT

ROWS = ["BM/W", "SGM/L", "StereoSGBM", "distill streamed", "distill disk-based",
        *(f"{name} {mode}" for name in ("stereodepth", "iresnet", "gwcnet", "psmnet")
          for mode in ("eval", "train"))]


def test_device_benchmark_runs_every_row_on_the_cpu(tmp_path):
    out = tmp_path / "device.json"
    done = subprocess.run(
        [sys.executable, "benchmarks/device.py", "--device", "cpu", "--tiny", "--no-tests",
         "--out", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    for name in ROWS:
        assert f"| {name} |" in done.stdout, name
    rows = {r["name"]: r for r in json.loads(out.read_text())["rows"]}
    assert set(ROWS) <= set(rows)
    for name, row in rows.items():
        assert math.isfinite(row["seconds"]) and row["seconds"] > 0, name
    assert 0 <= rows["BM/W"]["d1_noc"] <= 100
    assert rows["distill streamed"]["ratio"] > 0
