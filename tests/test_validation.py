"""Every config value checked before any work: unknown keys, wrong types, out-of-range
counts, each one line naming the key, the value and what is allowed; anything else one line
too (the catch-all), never a bare traceback."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import revlight
from revlight.app import run
from revlight.data import io
from revlight.data.io import DataError
from revlight.validation import ConfigError


@pytest.fixture
def root(synth_root):
    """The test kit's tiny synthetic dataset (debug=tiny's: 2 + 1 frames of 64 x 128)."""
    return synth_root


def task(root: Path, out: Path, *extra: str):
    return run(revlight.compose(["debug=tiny", f"data.root={root}", f"output_dir={out}",
                                 *extra]))


@pytest.mark.parametrize(("overrides", "line"), [
    (["task=proxies", "data.limit=abc"], "data.limit='abc': expected an integer (the first N"),
    (["task=proxies", "data.limit=-1"], "data.limit=-1: must be at least 0"),
    (["task=train_stereo", "backbone=stereodepth", "trainer.max_steps=two"],
     "trainer.max_steps='two': expected an integer (training steps; -1: no limit)"),
    (["task=train_stereo", "backbone=stereodepth", "trainer.max_steps=-5"],
     "trainer.max_steps=-5: must be at least -1"),
    (["task=train_stereo", "backbone=stereodepth", "+trainer.max_stepz=1"],
     "trainer.max_stepz=1: trainer has no key 'max_stepz' (a Lightning Trainer keyword); did "
     "you mean max_steps?"),
    (["task=export", "task.height=-64"], "task.height=-64: must be at least 1 (pixels)"),
    (["task=proxies", "+task.overwrit=true"],
     "task.overwrit=true: task has no key 'overwrit' (task=proxies's keys: overwrite, right"),
    (["task=proxies", "task.overwrite=yes"], "task.overwrite='yes': expected true or false"),
    (["task=distill", "consensus.n=0"], "consensus.n=0: must be at least 1"),
])
def test_a_bad_value_stops_before_any_work_naming_key_value_and_what_is_allowed(
        root, tmp_path, overrides, line):
    with pytest.raises(ConfigError) as info:
        task(root, tmp_path / "out", *overrides)
    assert str(info.value).startswith(line), str(info.value)
    assert not (tmp_path / "out").exists()  # nothing done, not even the folder


def cli(tmp_path: Path, *args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "revlight", f"hydra.run.dir={tmp_path / 'run'}",
                           *args], capture_output=True, text=True, cwd=tmp_path, timeout=300,
                          env={**os.environ, **(env or {})})


def error_line(result: subprocess.CompletedProcess) -> str:
    assert result.returncode == 1 and "Traceback" not in result.stderr, result.stderr
    (line,) = [l for l in result.stderr.splitlines() if l.startswith("error:")]
    return line


def test_a_chosen_groups_types_are_checked_on_the_command_line(root, tmp_path):
    line = error_line(cli(tmp_path, "task=distill", "debug=tiny", f"data.root={root}",
                          "consensus.n=ten", f"output_dir={tmp_path / 'o'}"))
    assert line == "error: consensus.n='ten': expected an integer (its default is 50)", line
    line = error_line(cli(tmp_path, "task=distill", "consensus=rc", "debug=tiny",
                          f"data.root={root}", "consensus.augment=maybe",
                          f"output_dir={tmp_path / 'o'}"))
    assert line.startswith("error: consensus.augment='maybe': expected true or false"), line


def test_resuming_another_networks_training_is_one_line(root, tmp_path):
    proxies = f"proxies={root / 'training' / 'disp_occ_0'}"
    task(root, tmp_path / "sd", "task=train_stereo", "backbone=stereodepth",
         "trainer.max_steps=1", proxies)
    with pytest.raises(DataError, match=r"last.ckpt: is the training of another network: "
                                        r"\d+ weights missing, \d+ extra"):
        task(root, tmp_path / "ir", "task=train_stereo", "backbone=iresnet",
             "trainer.max_steps=2", proxies, f"ckpt_path={tmp_path / 'sd/checkpoints/last.ckpt'}")


def test_frames_of_different_sizes_in_one_batch_are_one_line(tmp_path):
    rng = np.random.default_rng(0)
    for i, (h, w) in enumerate([(64, 128), (64, 128), (64, 160), (64, 160)]):
        for view in ("left", "right"):
            io.write_image(tmp_path / view / f"f{i}.png", rng.random((h, w, 3)))
        io.write_disparity(tmp_path / "gt" / f"f{i}.png", np.full((h, w), 4.0, np.float32))
    with pytest.raises(ValueError, match=r"frames f\d \(\d+x64\) and f\d \(\d+x64\) differ in "
                                         r"size and cannot share a batch: set a training crop"):
        run(revlight.compose(["task=train_stereo", "data=folder", f"data.root={tmp_path}",
                              "data.gt=gt", "backbone=stereodepth", "data.loader.crop=null",
                              "data.loader.batch_size=4", "trainer.max_steps=1",
                              f"proxies={tmp_path / 'gt'}", f"output_dir={tmp_path / 'o'}"]))


def test_an_unexpected_error_is_one_line_and_the_traceback_on_request(root, tmp_path):
    plugin = tmp_path / "boom.py"
    plugin.write_text("import lightning as L\n"
                      "class Boom(L.Callback):\n"
                      "    def on_train_start(self, trainer, module):\n"
                      "        raise KeyError('a bug somewhere')\n")
    args = ["task=train_stereo", "debug=tiny", f"data.root={root}", "backbone=stereodepth",
            f"proxies={root / 'training' / 'disp_occ_0'}", "+callbacks.extra.boom._target_=boom.Boom",
            f"output_dir={tmp_path / 'o'}"]
    env = {"PYTHONPATH": f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    line = error_line(cli(tmp_path, *args, env=env))
    assert line.startswith("error: KeyError: 'a bug somewhere' (an unexpected error: "
                           "REVLIGHT_TRACEBACK=1 shows where"), line
    shown = cli(tmp_path, *args, env={**env, "REVLIGHT_TRACEBACK": "1"})
    assert shown.returncode != 0 and "Traceback" in shown.stderr
