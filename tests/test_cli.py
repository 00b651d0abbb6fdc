"""The command line: python -m revlight and the revlight script, in fresh processes."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest


SCRIPT = Path(sys.executable).parent / "revlight"  # the console script of this environment


def revlight_cli(*args: str, tmp_path: Path, env: dict[str, str] | None = None,
                 script: bool = False) -> subprocess.CompletedProcess:
    command = [str(SCRIPT)] if script else [sys.executable, "-m", "revlight"]
    return subprocess.run(
        [*command, f"hydra.run.dir={tmp_path / 'run'}", *args],
        capture_output=True, text=True, cwd=tmp_path, timeout=120,
        env={**os.environ, **(env or {})},
    )


def test_task_list_prints_every_component(tmp_path):
    result = revlight_cli("task=list", tmp_path=tmp_path)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].split() == ["kind", "name", "provider", "module"]
    rows = {tuple(line.split()) for line in lines[2:] if line.strip()}
    assert ("matcher", "opencv_sgbm", "revlight-opencv", "revlight_opencv.matchers") in rows
    assert ("task", "list", "revlight", "revlight.tasks.list") in rows
    assert ("filter", "none", "revlight", "revlight.filters.basic") in rows
    assert "running task 'list' from revlight" in result.stderr  # logs stay off stdout


def test_console_script_and_no_plugins_switch(tmp_path):
    if not SCRIPT.is_file():
        pytest.fail(f"no console script {SCRIPT}: is revlight installed?")
    result = revlight_cli("task=list", tmp_path=tmp_path, script=True,
                          env={"REVLIGHT_NO_PLUGINS": "1"})
    assert result.returncode == 0, result.stderr
    assert "list" in result.stdout and "opencv_sgbm" not in result.stdout
    assert "plugins are off (REVLIGHT_NO_PLUGINS is set)" in result.stdout


def test_plugin_config_is_selectable_by_name(tmp_path):
    result = revlight_cli("matcher=opencv_sgbm", "matcher.max_disp=64", "--cfg", "job",
                          tmp_path=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "name: opencv_sgbm" in result.stdout and "max_disp: 64" in result.stdout


def test_unknown_option_lists_the_available_ones(tmp_path):
    result = revlight_cli("matcher=opencv_sgbn", tmp_path=tmp_path)
    assert result.returncode != 0
    assert "opencv_sgbm" in result.stderr and "opencv_bm" in result.stderr


def test_unknown_task_name_is_explained(tmp_path):
    result = revlight_cli("task.name=lst", tmp_path=tmp_path)
    assert result.returncode != 0
    assert "no task 'lst'; registered:" in result.stderr and "did you mean 'list'" in result.stderr


def test_a_task_runs_with_denormals_flushed(capsys):
    import torch

    import revlight
    from revlight.app import run

    if not torch.set_flush_denormal(False):
        pytest.skip("this CPU cannot flush denormals")
    tiny = torch.tensor([1e-30]) * 1e-10  # 1e-40: a denormal float32
    assert tiny.item() != 0.0
    run(revlight.compose(["task=list"]))  # in this process
    capsys.readouterr()
    assert (torch.tensor([1e-30]) * 1e-10).item() == 0.0
