"""The README's Python lines run as written, on a released network's file made locally."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import cv2
import numpy as np
import torch

import revlight
from helpers import ROOT
from revlight.backbones.module import predict_pair
from revlight.data import io


def test_the_readme_python_lines_run_as_written(tmp_path):
    (block,) = re.findall(r"^## From Python\n\n```python\n(.*?)^```",
                          (ROOT / "README.md").read_text(), re.M | re.S)
    rng = np.random.default_rng(0)
    wide = (rng.random((60, 110, 3)) * 255).astype(np.uint8)
    left, right = wide[:, :100], wide[:, 10:]  # disparity 10 everywhere
    cv2.imwrite(str(tmp_path / "left.png"), left[:, :, ::-1])
    cv2.imwrite(str(tmp_path / "right.png"), right[:, :, ::-1])
    torch.manual_seed(0)
    net = revlight.build("backbone", "psmnet", max_disp=192).eval()
    folder = tmp_path / "ckpts"
    folder.mkdir()
    torch.save({"state_dict": {f"module.{k}": v for k, v in net.state_dict().items()}},
               folder / "reversing_psmnet_kitti.tar")  # as docs/models.md says to save it
    script = block + "import numpy\nnumpy.save('disparity.npy', disparity)\n"
    result = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True,
                            text=True, timeout=300,
                            env={**os.environ, "REVLIGHT_CHECKPOINTS": str(folder)})
    assert result.returncode == 0, result.stderr
    got = np.load(tmp_path / "disparity.npy")
    with torch.no_grad():
        image = lambda p: torch.from_numpy(io.read_image(p)).permute(2, 0, 1)[None]  # noqa: E731
        expected = predict_pair(net, image(tmp_path / "left.png"), image(tmp_path / "right.png"))
    assert got.shape == (60, 100)
    np.testing.assert_allclose(got, expected[0, 0].numpy(), atol=1e-4)
    picture = io.read_raw_image(tmp_path / "disparity.png", "a picture")
    assert picture.shape[1] == 100 and picture.shape[0] > 60  # the map and its colour bar
