"""Hydra multirun sweeps (basic and joblib launchers) and task=report's table and plot."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import revlight
from revlight.app import run
from revlight.data import io
from revlight.data.io import DataError

TINY = ["debug=tiny"]  # 2 + 1 frames of 64 x 128 (conf/debug/tiny.yaml)


@pytest.fixture(scope="module")
def data_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep") / "data"
    run(revlight.compose(["task=synth", f"data.root={root}", *TINY,
                          f"output_dir={root.parent / 'synth'}"]))
    return root


def multirun(data_root, sweep_dir, *extra):
    command = [sys.executable, "-m", "revlight", "-m", "task=proxies", f"data.root={data_root}",
               *TINY, "filter.top=0.2,0.4", f"hydra.sweep.dir={sweep_dir}", *extra]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]


@pytest.mark.parametrize("launcher", ["basic", "joblib"])
def test_a_sweep_and_its_report(data_root, tmp_path, launcher):
    extra = []
    if launcher == "joblib":
        pytest.importorskip("hydra_plugins.hydra_joblib_launcher")
        extra = ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"]
    sweep = tmp_path / "sweep"
    multirun(data_root, sweep, *extra)
    jobs = {p.name: json.loads((p / "metrics.json").read_text()) for p in sweep.iterdir()
            if p.is_dir()}
    assert sorted(jobs) == ["0", "1"]
    # a larger share per WILD measure keeps more pixels
    assert jobs["0"]["noc"]["density"] < jobs["1"]["noc"]["density"]
    result = run(revlight.compose(["task=report", f"sweep_dir={sweep}",
                                   f"output_dir={tmp_path / 'r'}"]))
    assert result["swept"] == ["filter.top"]
    assert [(j["job"], j["overrides"]["filter.top"]) for j in result["jobs"]] == [
        ("0", "0.2"), ("1", "0.4")]
    assert [j["metrics"] for j in result["jobs"]] == [jobs["0"], jobs["1"]]
    table = (sweep / "report.md").read_text().splitlines()
    assert table[0].startswith("| job | filter.top | noc d1 |")
    assert table[2].startswith(f"| 0 | 0.2 | {jobs['0']['noc']['d1']:.2f} |")
    # matplotlib: one panel per metric, lines over the numeric key, PNG and SVG
    assert io.read_image(sweep / "report.png").shape[2] == 3
    svg = (sweep / "report.svg").read_text()
    for metric in ("noc.d1", "noc.epe", "noc.density"):
        assert f"<!-- {metric} against filter.top -->" in svg
    assert svg.count('<g id="line2d_') > 3 and result["svg"] == str(sweep / "report.svg")
    assert json.loads((sweep / "report.json").read_text())["swept"] == ["filter.top"]
    # one frame of every job beside its error, labelled, with the legends
    from revlight.viz import colorize_disparity

    result = run(revlight.compose(["task=report", f"sweep_dir={sweep}", "task.frame=000000_10",
                                   "viz.max_disp=48", f"output_dir={tmp_path / 'r'}"]))
    sheet = io.read_raw_image(sweep / "report_000000_10.png", "a sheet")[:, :, ::-1]
    proxy = io.read_disparity(sweep / "0" / "proxies" / "000000_10.png")
    h, w = proxy.shape
    assert sheet.shape == (3 * h + 42 + 28, 2 * w, 3) and result["sheet"].endswith(".png")
    np.testing.assert_array_equal(sheet[h + 20:2 * h, :w], colorize_disparity(proxy, 48.0)[20:])
    with pytest.raises(DataError, match="no job holds a map of frame 'nope'"):
        run(revlight.compose(["task=report", f"sweep_dir={sweep}", "task.frame=nope",
                              f"output_dir={tmp_path / 'r'}"]))


def test_report_errors(tmp_path):
    with pytest.raises(DataError, match="no such sweep folder"):
        run(revlight.compose(["task=report", f"sweep_dir={tmp_path / 'none'}",
                              f"output_dir={tmp_path}"]))
    with pytest.raises(DataError, match="is it the folder of a multirun"):
        run(revlight.compose(["task=report", f"sweep_dir={tmp_path}", f"output_dir={tmp_path}"]))
    with pytest.raises(DataError, match="needs sweep_dir=DIR"):
        run(revlight.compose(["task=report", f"output_dir={tmp_path}"]))
    job = tmp_path / "sweep" / "0"
    (job / ".hydra").mkdir(parents=True)
    (job / ".hydra" / "overrides.yaml").write_text("- !!python/object:os.system ls\n")
    with pytest.raises(DataError, match=r"0/.hydra/overrides.yaml: cannot be read as a job's "
                                        r"Hydra record"):  # a YAML tag: one line, nothing run
        run(revlight.compose(["task=report", f"sweep_dir={tmp_path / 'sweep'}",
                              f"output_dir={tmp_path / 'r'}"]))
    (job / ".hydra" / "overrides.yaml").write_text("- matcher=bm\n")
    (job / "metrics.json").write_text("{")
    with pytest.raises(DataError, match=r"0/metrics.json: cannot be read as a job's metrics"):
        run(revlight.compose(["task=report", f"sweep_dir={tmp_path / 'sweep'}",
                              f"output_dir={tmp_path / 'r'}"]))


def test_report_of_jobs_without_metrics_and_categorical_values(tmp_path):
    for job, (matcher, d1) in enumerate([("bm", 4.0), ("sgm", 9.0), ("opencv_sgbm", None)]):
        folder = tmp_path / str(job)
        (folder / ".hydra").mkdir(parents=True)
        (folder / ".hydra" / "overrides.yaml").write_text(
            f"- +experiment=x\n- matcher={matcher}\n")
        if d1 is not None:
            (folder / "metrics.json").write_text(json.dumps({"noc": {"d1": d1, "epe": 1.0}}))
    result = run(revlight.compose(["task=report", f"sweep_dir={tmp_path}",
                                   f"output_dir={tmp_path / 'r'}"]))
    assert result["swept"] == ["matcher"]  # +experiment is the same in every job
    table = (tmp_path / "report.md").read_text()
    assert "| 2 | opencv_sgbm | no metrics.json |" in table
    assert (tmp_path / "report.png").is_file()
    # a categorical key: grouped bars, one per job with the metric, in each panel
    svg = (tmp_path / "report.svg").read_text()
    assert "<!-- noc.d1 against matcher -->" in svg and "<!-- noc.epe against matcher -->" in svg
    assert "<!-- bm -->" in svg and "<!-- sgm -->" in svg
    with pytest.raises(DataError, match="task.x='gamma' is not a swept key"):
        run(revlight.compose(["task=report", f"sweep_dir={tmp_path}", "task.x=gamma",
                              f"output_dir={tmp_path / 'r'}"]))


def test_report_shows_the_columns_asked_for(tmp_path):
    # Table 2's columns of Table 1's sweep: counts without decimals, rates with 2
    for job, (valid, correct) in enumerate([(1000, 980), (4000, 3600)]):
        folder = tmp_path / str(job)
        (folder / ".hydra").mkdir(parents=True)
        (folder / ".hydra" / "overrides.yaml").write_text(f"- +experiment=e{job}\n")
        (folder / "metrics.json").write_text(json.dumps({"protocol": "proxy", "noc": {
            "valid": valid, "correct": correct, "accuracy": 100 * correct / valid,
            "d1": 100 - 100 * correct / valid, "epe": 1.0, "density": 50.0}}))
    run(revlight.compose(["task=report", f"sweep_dir={tmp_path}", "task.columns=[valid,correct,accuracy]",
                          f"output_dir={tmp_path / 'r'}"]))
    table = (tmp_path / "report.md").read_text().splitlines()
    assert table[0] == "| job | experiment | noc valid | noc correct | noc accuracy |"
    assert table[2:] == ["| 0 | e0 | 1000 | 980 | 98.00 |", "| 1 | e1 | 4000 | 3600 | 90.00 |"]


def test_report_without_matplotlib_writes_the_table_and_says_why_no_plot(tmp_path, monkeypatch,
                                                                          capsys):
    import importlib.util

    for job, top in enumerate((0.2, 0.4)):
        folder = tmp_path / str(job)
        (folder / ".hydra").mkdir(parents=True)
        (folder / ".hydra" / "overrides.yaml").write_text(f"- filter.top={top}\n")
        (folder / "metrics.json").write_text(json.dumps({"noc": {"d1": 3.0 + job, "epe": 1.0}}))
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "matplotlib" else real(name, *a))
    result = run(revlight.compose(["task=report", f"sweep_dir={tmp_path}", "task.metric=noc.d1",
                                   f"output_dir={tmp_path / 'r'}"]))
    assert "plot" not in result and not (tmp_path / "report.png").exists()
    assert (tmp_path / "report.md").is_file()
    assert "no plot: matplotlib is not installed (pip install 'revlight[plot]')" in capsys.readouterr().out


def test_report_plot_has_units_marks_failed_jobs_and_the_trade_off_of_proxies(tmp_path):
    for job, (top, density, d1) in enumerate([(0.2, 20.0, 2.0), (0.4, 40.0, 3.5), (0.6, None, None),
                                              (0.8, 80.0, 7.0)]):
        folder = tmp_path / str(job)
        (folder / ".hydra").mkdir(parents=True)
        (folder / ".hydra" / "overrides.yaml").write_text(f"- filter.top={top}\n")
        if density is not None:
            (folder / "metrics.json").write_text(json.dumps(
                {"noc": {"d1": d1, "epe": 1.0, "density": density}}))
    run(revlight.compose(["task=report", f"sweep_dir={tmp_path}", f"output_dir={tmp_path / 'r'}"]))
    svg = (tmp_path / "report.svg").read_text()
    for label in ("noc d1 (%)", "noc epe (px)", "noc density (%)", "job 2: no metrics",
                  "D1 against density (noc)"):
        assert f"<!-- {label} -->" in svg, label


def test_the_slurm_launcher_config_composes():
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    done = subprocess.run([sys.executable, "-m", "revlight", "hydra/launcher=slurm", "task=list",
                           "hydra.launcher.partition=gpu", "--cfg", "hydra"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    from omegaconf import OmegaConf

    launcher = OmegaConf.create(done.stdout).hydra.launcher
    assert launcher._target_.endswith("submitit_launcher.SlurmLauncher")
    assert (launcher.partition, launcher.timeout_min, launcher.max_num_timeout) == ("gpu", 1440, 3)
