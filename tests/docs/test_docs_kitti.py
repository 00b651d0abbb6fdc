"""Every command of docs/reproducing.md's KITTI section runs as written, shrunk with
``debug=tiny trainer=cpu``, on dataset trees shaped like the real ones
(``revlight.data.layouts``), and each table it makes has every row it should.

The commands run in the order the page gives them (the reports read the sweeps before them,
Table 6 the stages of Table 3), in a scratch folder, with ``REVLIGHT_DATA`` set to the trees
(the page's own ``export REVLIGHT_DATA=...`` names the user's folder).
"""

from __future__ import annotations

import json
import math
import os
import shlex
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from revlight.data import layouts

from helpers import ROOT, commands, section

PAGE = ROOT / "docs" / "reproducing.md"
SHRINK = ["debug=tiny", "trainer=cpu"]


def swept(arguments: list[str]) -> int:
    """How many jobs a multirun's overrides make: the product of its comma-separated values
    (a bracketed list is one value)."""
    count = 1
    for arg in arguments:
        key, _, value = arg.partition("=")
        if value and not value.startswith("[") and "," in value:
            count *= len(value.split(","))
    return count


def overrides(arguments: list[str]) -> dict[str, str]:
    return {a.partition("=")[0].lstrip("+"): a.partition("=")[2] for a in arguments if "=" in a}


@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    root = tmp_path_factory.mktemp("datasets")
    layouts.write_all(root)
    return root


def run_command(line: str, cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess:
    args = shlex.split(line)
    assert args[:3] == ["python", "-m", "revlight"], f"not a revlight command: {line}"
    done = subprocess.run([sys.executable, "-m", "revlight", *args[3:], *SHRINK], cwd=cwd,
                          env=env, capture_output=True, text=True, timeout=1500)
    assert done.returncode == 0, f"{line}\n{done.stdout[-3000:]}\n{done.stderr[-5000:]}"
    return done


def report_rows(table: str) -> list[list[str]]:
    """The body rows of a markdown table, as cells."""
    rows = [line.strip("|").split("|") for line in table.splitlines() if line.startswith("|")]
    return [[cell.strip() for cell in row] for row in rows[2:]]


def test_the_kitti_section_runs_as_written(datasets, tmp_path):
    lines = commands(section(PAGE.read_text(), "KITTI"))
    env = {**os.environ, "REVLIGHT_DATA": str(datasets), "REVLIGHT_NO_PLUGINS": "1"}
    sweeps: dict[str, int] = {}
    seen_tables = set()
    for line in lines:
        if line.startswith("export "):
            assert line.split()[1].startswith("REVLIGHT_DATA="), line
            continue
        args = shlex.split(line)[3:]
        given = overrides(args)
        done = run_command(line, tmp_path, env)
        if "-m" in args:  # a sweep: every job wrote its metrics, in the protocol it says
            folder = tmp_path / given["hydra.sweep.dir"]
            jobs = sorted(p for p in folder.iterdir() if (p / ".hydra").is_dir())
            assert len(jobs) == swept(args), line
            for job in jobs:
                metrics = json.loads((job / "metrics.json").read_text())
                # a network's evaluation (Tables 3, 4, 7), else Table 1's proxies
                network = "evaluate" in json.loads((job / "stages.json").read_text())
                assert metrics["protocol"] == ("network" if network else "proxy"), job
                assert 0 <= metrics["all"]["d1"] <= 100 and not math.isnan(metrics["all"]["d1"])
            sweeps[given["hydra.sweep.dir"]] = len(jobs)
        elif given.get("task") == "report":
            rows = report_rows((tmp_path / given["sweep_dir"] / "report.md").read_text())
            assert len(rows) == sweeps[given["sweep_dir"]], line
            columns = given.get("task.columns", "[d1,epe,density]").strip("[]").split(",")
            header = [cell.strip() for cell in done.stdout.splitlines()[0].strip("|").split("|")]
            for column in columns:
                assert f"all {column}" in header, (column, header)
            every = [header.index(f"all {column}") for column in columns]
            for row in rows:  # every job's row has its values (DrivingStereo has no noc)
                assert "no metrics.json" not in row and all(row[i] for i in every), row
            seen_tables.add(given["sweep_dir"])
        elif given.get("task") == "predict":
            out = tmp_path / given["output_dir"]
            with zipfile.ZipFile(out / "submission.zip") as archive:
                names = sorted(archive.namelist())
            assert names == sorted(f"disp_0/{p.name}" for p in (out / "predictions").glob("*.png"))
            assert len(names) == 2  # debug=tiny: the first 2 frames of KITTI 2015's testing split
            seen_tables.add("submission")
        else:  # a single experiment: its folder names the network it trained
            name = given["experiment"]
            assert (tmp_path / "outputs" / "experiments" / name / "stages.json").is_file()
    # Tables 1, 3, 4 and 7 are sweeps; 2 and 5 reports of them; 6 the submission
    assert len(sweeps) == 4 and len(seen_tables) == 4 + 1


def test_the_section_names_every_table_of_the_paper():
    text = section(PAGE.read_text(), "KITTI")
    for table in range(1, 8):
        assert f"### Table {table}:" in text
