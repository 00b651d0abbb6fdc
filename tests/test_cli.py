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


@pytest.mark.parametrize(("setting", "kept"), [(None, True), ("system", False)])
def test_a_task_keeps_freed_memory_unless_told_not_to(setting, kept, monkeypatch):
    from revlight import app, native

    calls = []
    monkeypatch.setattr(native, "keep_freed_memory", lambda: calls.append(1) or True)
    if setting is None:
        monkeypatch.delenv("REVLIGHT_MALLOC", raising=False)
    else:
        monkeypatch.setenv("REVLIGHT_MALLOC", setting)
    app.process_settings()
    assert bool(calls) == kept


def test_keep_freed_memory_takes_with_glibc():
    import platform

    from revlight import native

    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        pytest.skip("not glibc")
    assert native.keep_freed_memory() is True


TINY = ["debug=tiny", "data.limit=1"]  # one frame of 64 x 128 (conf/debug/tiny.yaml)


@pytest.mark.parametrize(("value", "shown"), [("0", "got 0"), ("-4", "got -4"),
                                              ("abc", "got 'abc'")])
def test_a_bad_max_disp_is_one_line_naming_the_component(value, shown, tmp_path):
    result = revlight_cli("task=proxies", f"data.root={tmp_path / 'synth'}", *TINY,
                          f"matcher.max_disp={value}", f"output_dir={tmp_path / 'o'}",
                          tmp_path=tmp_path)
    assert result.returncode == 1
    (line,) = [l for l in result.stderr.splitlines() if l.startswith("error:")]
    assert "matcher=bm: max_disp must be a positive integer" in line and shown in line
    assert "Traceback" not in result.stderr


def test_output_dir_that_is_a_file_is_one_line(tmp_path):
    (tmp_path / "taken").write_text("")
    result = revlight_cli("task=proxies", f"data.root={tmp_path / 'synth'}", *TINY,
                          f"output_dir={tmp_path / 'taken' / 'out'}", tmp_path=tmp_path)
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert f"error: {tmp_path / 'taken'}: is a file, so output_dir=" in result.stderr


def test_a_full_disk_is_one_line_and_leaves_no_temporary_file(tmp_path):
    code = (
        "import errno, os, sys\n"
        "real = os.replace\n"
        "def full(src, dst):\n"
        "    if str(dst).endswith('.png') and 'proxies' in str(dst):\n"
        "        raise OSError(errno.ENOSPC, 'No space left on device', str(dst))\n"
        "    return real(src, dst)\n"
        "os.replace = full\n"
        f"sys.argv = ['revlight', 'hydra.run.dir={tmp_path / 'run'}', 'task=proxies', "
        f"'data.root={tmp_path / 'synth'}', {', '.join(repr(t) for t in TINY)}, "
        f"'output_dir={tmp_path / 'o'}']\n"
        "from revlight.app import main\nmain()\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            cwd=tmp_path, timeout=120)
    assert result.returncode == 1 and "Traceback" not in result.stderr, result.stderr
    (line,) = [l for l in result.stderr.splitlines() if l.startswith("error:")]
    # the file named, which the os's message leaves out
    assert f"error: {tmp_path / 'o' / 'proxies'}" in line and ".png: could not be written " \
        "(No space left on device)" in line, line
    assert not list((tmp_path / "o").rglob("*.tmp"))


def _files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


def test_output_dir_is_the_run_folder_and_task_list_writes_nothing(tmp_path):
    command = [sys.executable, "-m", "revlight"]
    run = lambda *args: subprocess.run([*command, *args], capture_output=True, text=True,  # noqa: E731
                                       cwd=tmp_path, timeout=120)
    listed = run("task=list")
    assert listed.returncode == 0, listed.stderr
    assert _files(tmp_path) == []  # no outputs/, no .hydra, no log
    made = run("task=synth", "output_dir=mine", f"data.root={tmp_path / 'data'}",
               "data.n_train=1", "data.n_test=1")
    assert made.returncode == 0, made.stderr
    assert not (tmp_path / "outputs").exists()
    assert _files(tmp_path / "mine") == [".hydra/config.yaml", ".hydra/hydra.yaml",
                                         ".hydra/overrides.yaml", "revlight.log"]
    assert "output_dir=mine" in (tmp_path / "mine" / ".hydra" / "overrides.yaml").read_text()
    assert "running task 'synth'" in (tmp_path / "mine" / "revlight.log").read_text()
    assert "output_dir: mine" in (tmp_path / "mine" / ".hydra" / "config.yaml").read_text()
    default = run("task=synth", f"data.root={tmp_path / 'data'}", "data.n_train=1",
                  "data.n_test=1")
    assert default.returncode == 0, default.stderr
    (folder,) = (tmp_path / "outputs" / "synth").iterdir()  # outputs/<task>/<time> otherwise
    assert (folder / ".hydra" / "config.yaml").is_file() and (folder / "revlight.log").is_file()


def test_lightning_lines_are_printed_once_without_tips(tmp_path):
    data = [f"data.root={tmp_path / 'data'}", "debug=tiny"]
    made = revlight_cli("task=synth", *data, tmp_path=tmp_path)
    assert made.returncode == 0, made.stderr
    trained = revlight_cli("task=train_stereo", *data, "backbone=stereodepth",
                           "trainer.accelerator=cpu", f"output_dir={tmp_path / 'train'}",
                           f"proxies={tmp_path / 'data' / 'training' / 'disp_occ_0'}",
                           tmp_path=tmp_path)
    assert trained.returncode == 0, trained.stderr
    lines = [line for line in trained.stderr.splitlines() if "it/s" not in line]
    assert sum("GPU available" in line for line in lines) == 1
    assert not any("litlogger" in line or "Tip:" in line for line in lines)
    assert not any("LeafSpec" in line or "weights_only" in line for line in lines)
    log = (tmp_path / "run" / "revlight.log").read_text()  # hydra.run.dir, given above
    assert "GPU available" in log  # Lightning's lines reach the run's log file too


def test_a_misspelt_option_is_one_line_with_the_closest_names(tmp_path):
    for args, line in (
        (["+experiment=psmnet_mcn_bmv"], "error: no experiment option 'psmnet_mcn_bmv' "
                                         "(conf/experiment/ and the plugins'): did you mean "
                                         "psmnet_mcn_bmw"),
        (["-m", "backbone=psmnet,gwcnett"], "error: no backbone option 'gwcnett'"),
        (["logger=[csv,tensorbord]"], "did you mean tensorboard?"),
        (["backbone=xyz"], "its options: gwcnet, iresnet, psmnet, raftstereo, stereodepth"),
    ):
        result = revlight_cli(*args, tmp_path=tmp_path)
        assert result.returncode == 1
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and line in lines[0], result.stderr
