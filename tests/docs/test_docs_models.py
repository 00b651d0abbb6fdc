"""docs/models.md: the commands of RAFT-Stereo's released models run as written (shrunk with
debug=tiny), on a file of the official layout made locally and saved where the page says."""

from __future__ import annotations

import os
import subprocess
import sys

import cv2
import numpy as np
import torch

import revlight
from helpers import ROOT, commands, section

DOC = ROOT / "docs" / "models.md"


def test_the_raftstereo_commands_run_as_written(tmp_path):
    home = tmp_path / "home"
    folder = home / ".cache" / "revlight" / "checkpoints"
    folder.mkdir(parents=True)
    torch.manual_seed(0)
    net = revlight.build("backbone", "raftstereo")
    state = {f"module.{k}": v for k, v in net.state_dict().items()}  # the released layout
    for name in ("raftstereo-middlebury", "raftstereo-sceneflow"):
        torch.save(state, folder / f"{name}.pth")
    rng = np.random.default_rng(0)
    wide = (rng.random((60, 110, 3)) * 255).astype(np.uint8)
    cv2.imwrite(str(tmp_path / "left.png"), wide[:, :100])
    cv2.imwrite(str(tmp_path / "right.png"), wide[:, 10:])
    env = {**os.environ, "HOME": str(home)}
    env.pop("REVLIGHT_CHECKPOINTS", None)
    # the consensus the fine-tuning reads: proxies of the tiny training frames
    made = subprocess.run([sys.executable, "-m", "revlight", "task=proxies", "debug=tiny",
                           "output_dir=out/made"], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=600)
    assert made.returncode == 0, made.stderr
    (tmp_path / "out" / "consensus").mkdir()
    (tmp_path / "out" / "made" / "proxies").rename(tmp_path / "out" / "consensus" / "consensus")
    found = commands(section(DOC.read_text(), "RAFT-Stereo's released models"))
    assert len(found) == 2
    for command in found:
        done = subprocess.run(["bash", "-c", f"{command} debug=tiny".replace(
            "python -m", f"{sys.executable} -m", 1)], cwd=tmp_path, env=env,
            capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, (command, done.stderr[-3000:])
        assert "no sha256 recorded for 'raftstereo-" in done.stderr or "init_ckpt" in command
    prediction = cv2.imread(str(tmp_path / "out" / "raft_mine" / "predictions" / "left.png"),
                            cv2.IMREAD_UNCHANGED)
    assert prediction.shape == (60, 100) and prediction.dtype == np.uint16
    assert (tmp_path / "out" / "raft_tuned" / "checkpoints" / "last.ckpt").is_file()
