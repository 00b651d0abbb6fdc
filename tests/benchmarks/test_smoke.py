"""Every script in benchmarks/ runs its smoke mode (``--smoke DIR``: every row at toy size)
and prints its markdown table.

A new script needs an entry in ``TABLES``: the header of the table it prints and the first
cells of the rows it must print, so that the test fails when the script breaks.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time

import pytest
from helpers import ROOT

BENCHMARKS = ROOT / "benchmarks"
SCRIPTS = sorted(p.name for p in BENCHMARKS.glob("*.py") if not p.name.startswith("_"))

MATCHING = ("bm", "bm+wild", "bm+wild-torch", "bm+wild-own", "sgm", "sgm-torch", "sgm+lrc",
            "opencv_sgbm", "opencv_sgbm+lrc", "opencv_sgbm_hh", "opencv_sgbm_3way")
BACKBONES = ("stereodepth", "iresnet", "gwcnet", "psmnet", "raftstereo")

#: script -> (the header cells of its table, the first cells of the rows it must print).
TABLES: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "backbones.py": (("backbone", "parameters (M)", "eval 64 x 128, B=1 (s)",
                      "peak RSS growth, eval (MB)", "train step 64 x 64, B=2 (s)",
                      "peak RSS growth, train (MB)"), BACKBONES),
    "collapse.py": (("init_disp", "flip_p", "seed", "collapsed", "from step", "lowest mean (px)",
                     "last mean (px)"), ("none", "6")),
    "completion_errors.py": (("region", "pixels", "density %", "D1 %"),
                             ("objects, labelled", "objects, empty", "rest, labelled",
                              "rest, empty")),
    "completion_inputs.py": (("input points", "objects D1 %", "rest D1 %"),
                             ("proxies", "ground truth", "ground truth, no objects", "none")),
    "conv_forms.py": (("layer", "input -> output, kernel", "oneDNN ms", "channels-first ms",
                       "unfold ms", "taps ms", "linear ms", "fastest", "largest difference"),
                      ("small 3 x 3", "small 1 x 1")),
    "consensus.py": (("method", "s / frame", "frames / min", "x disk", "files per frame",
                      "peak MB"),
                     ("disk (N single inferences via PNG)", "streaming (batch 2)",
                      "streaming, channels-last weights")),
    "denormal.py": (("denormals", "seconds a step", "denormal gradient values"),
                    ("kept", "flushed")),
    "device.py": (("row", "device", "size", "s", "peak MB", "result", "target met"),
                  ("BM/W", "SGM/L", "StereoSGBM", "distill streamed", "distill disk-based",
                   *(f"{name} {mode}" for name in BACKBONES for mode in ("eval", "train")))),
    "kitti_cost.py": (("stage", "work", "GFLOP per step (or per frame)", "steps or frames",
                       "total PFLOP", "hours at the rate", "params", "memory estimate", "disk"),
                      ("proxies", "train_mcn", "distill", "train_stereo", "evaluate",
                       "Table 3 row")),
    "raft_official.py": (("RAFT-Stereo", "revlight (s)", "official code (s)"),
                         ("eval 64 x 128, B=1, 2 updates", "train step 64 x 128, B=2, 2 updates")),
    "matching.py": (("input", "method", "s / frame", "x SGBM", "peak MB", "density Noc %",
                     "D1 Noc %", "EPE Noc", "BAD1 Noc %", "D1 All %", "EPE All"),
                    ("kitti", "synth")),
    "mcn_parts.py": (("what", "size", "ms"),
                     ("correlation, torch", "correlation, native", "concatenation, fresh memory",
                      "concatenation, kept memory", "MCN train step: convolutions",
                      "MCN train step: the rest", "MCN train step, one process",
                      "MCN train step, two processes side by side",
                      "MCN train step, two Python threads")),
    "rates.py": (("what", "size", "GFLOP", "seconds", "GFLOP/s", "x PSMNet"),
                 ("PSMNet train step", "MCN train step, channels-last",
                  "MCN train step, channels-first", "MCN network alone, channels-last",
                  "consensus, N = 2")),
    "steps.py": (("what", "size", "seconds"),
                 ("MCN train step, width 0.25", "distill N = 2, width 0.25",
                  "MCN train step, width 0.5", "distill N = 2, width 0.5",
                  "stereodepth train step", "stereodepth eval", "psmnet train step",
                  "psmnet eval", "psmnet train step, after one BM/W in the process")),
    "supervision.py": (("supervision", "experiment", "labels density Noc (%)",
                        "labels D1 Noc (%)", "network D1 All (%)", "network D1 Noc (%)",
                        "network EPE Noc (px)", "stages (s)"),
                       ("MCN-BM/W-ARC", "BM/W", "SGM/L")),
    "table1.py": (("proxies", "density Noc", "d1 Noc", "epe Noc", "bad1 Noc", "D1 All", "seconds"),
                  ("BM/W", "SGM/L", "MCN-BM/W", "MCN-BM/W-R", "MCN-BM/W-RC", "MCN-BM/W-AC",
                   "MCN-BM/W-ARC", "MCN-SGM/L-ARC", "MCN-BM/W-ARC (p 0.1)")),
    "table3.py": (("supervision", "proxy density Noc", "proxy D1 Noc", "test D1 Noc",
                   "test EPE Noc", "test D1 All", "train seconds"),
                  ("PHOTO", "BM/W", "SGM/L", "MCN-BM/W-ARC", "MCN-SGM/L-ARC")),
    "wild_errors.py": (("textures", "images", "pixels", "raw BM > 1 px %", "BM/W density %",
                        "BM/W > 1 px %", "ratio", "wrong ones far (< 3 px) %",
                        "wrong ones on sky %"), ("mixed", "rich")),
    "wild_reference.py": (("setting", "synth_mixed_test_000003: disparity = % / IoU"),
                          ("defaults", "matcher.edges=valid", "matcher.grey=luma",
                           "filter.apkr_mode=own", "filter.ties=all", "filter.med_border=valid",
                           "filter.dsm_index=exact", "filter.lrc_valid=true",
                           "all of revlight's variants")),
}
#: Rows a script prints for each first cell of its ``TABLES`` entry, where not at least one.
COUNTS = {"matching.py": len(MATCHING), "wild_errors.py": 4}


def device_rows(folder) -> None:
    """``device.py --smoke DIR`` is ``--device cpu --tiny --no-tests --out DIR/device.json``:
    its rows, with finite timings and their results."""
    rows = {r["name"]: r for r in json.loads((folder / "device.json").read_text())["rows"]}
    assert set(TABLES["device.py"][1]) <= set(rows)
    for name, row in rows.items():
        assert math.isfinite(row["seconds"]) and row["seconds"] > 0, name
    assert 0 <= rows["BM/W"]["d1_noc"] <= 100
    assert rows["distill streamed"]["ratio"] > 0


#: script -> a check of what its smoke run wrote in its folder.
WRITTEN = {"device.py": device_rows}


def table_rows(stdout: str, header: tuple[str, ...]) -> list[list[str]]:
    """The cells of the rows of the markdown table whose header is ``header`` in ``stdout``."""
    lines = stdout.splitlines()
    head = "| " + " | ".join(header) + " |"
    assert head in lines, f"no table headed {head!r} in:\n{stdout[-3000:]}"
    start = lines.index(head)
    separator = lines[start + 1]
    assert separator.startswith("|") and separator.count("|") == len(header) + 1, separator
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        cells = [cell.strip() for cell in line.strip().strip("|").split(" | ")]
        assert len(cells) == len(header), f"{line!r} has {len(cells)} cells, not {len(header)}"
        rows.append(cells)
    return rows


def run_smoke(script: str, folder) -> subprocess.CompletedProcess:
    """``python benchmarks/<script> --smoke <folder>``, in ``folder`` (whatever it writes
    lands there), one thread, no data root but the smoke folder's."""
    folder.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "REVLIGHT_DATA": str(folder / "data")}
    return subprocess.run([sys.executable, str(BENCHMARKS / script), "--smoke", str(folder)],
                          cwd=folder, env=env, capture_output=True, text=True, timeout=300)


def test_the_scripts_are_found():
    assert {"matching.py", "device.py", "table1.py"} <= set(SCRIPTS)


@pytest.mark.parametrize("script", SCRIPTS)
def test_benchmark_smoke_run_prints_its_table(script, tmp_path):
    assert script in TABLES, (f"benchmarks/{script} has no smoke check: give it --smoke DIR "
                              "(every row at toy size) and add its table to TABLES here")
    start = time.perf_counter()
    done = run_smoke(script, tmp_path / "smoke")
    seconds = time.perf_counter() - start
    assert done.returncode == 0, f"{script} failed after {seconds:.0f} s:\n{done.stderr[-4000:]}"
    header, first_cells = TABLES[script]
    rows = table_rows(done.stdout, header)
    found = [row[0] for row in rows]
    for cell in first_cells:
        assert cell in found, f"{script}: no row {cell!r} in {found}"
        if script in COUNTS:
            assert found.count(cell) == COUNTS[script], (script, cell, found)
    assert not (tmp_path / "smoke" / "outputs").exists(), "the smoke run wrote to outputs/"
    if script in WRITTEN:
        WRITTEN[script](tmp_path / "smoke")
