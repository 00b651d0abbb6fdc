"""task=check_data finds each kind of problem and names its file; the CLI says it in a line."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

import revlight
from revlight.app import run
from revlight.data import io
from revlight.tasks.check_data import encoding_problem

H, W = 20, 200


def kitti(root, n=6):
    base = root / "training"
    rng = np.random.default_rng(0)
    x = np.arange(W, dtype=np.float32)
    gt = np.broadcast_to(5 + x / 4, (H, W)).astype(np.float32)  # up to ~55 px
    for i in range(n):
        stem = f"{i:06d}_10"
        io.write_image(base / "image_2" / f"{stem}.png", rng.random((H, W, 3)))
        io.write_image(base / "image_3" / f"{stem}.png", rng.random((H, W, 3)))
        io.write_disparity(base / "disp_occ_0" / f"{stem}.png", gt)
    return base, gt


def raw_png16(path, values):
    cv2.imwrite(str(path), np.clip(values, 0, 65535).astype(np.uint16))


def test_every_problem_is_reported_with_its_file(tmp_path, capsys):
    base, gt = kitti(tmp_path)
    (base / "image_3" / "000000_10.png").unlink()  # missing right image
    io.write_image(base / "image_3" / "000001_10.png", np.zeros((H, W - 8, 3)))  # size mismatch
    (base / "image_2" / "000002_10.png").write_bytes(b"not a png at all")  # corrupt
    raw_png16(base / "disp_occ_0" / "000003_10.png", gt)  # stored x1
    raw_png16(base / "disp_occ_0" / "000004_10.png", gt * 16)  # stored x16 (OpenCV)
    raw_png16(base / "disp_occ_0" / "000005_10.png", gt * 65536)  # saturated
    cfg = revlight.compose(["task=check_data", "data=kitti2015", f"data.root={tmp_path}",
                            f"output_dir={tmp_path / 'out'}"])
    with pytest.raises(SystemExit) as info:
        run(cfg)
    assert info.value.code == 1
    lines = capsys.readouterr().out.strip().splitlines()
    expected = [
        ("image_3/000000_10.png", "no such file"),
        ("image_3/000001_10.png", f"size {W - 8}x{H} differs from the left image"),
        ("image_2/000002_10.png", "unreadable or corrupt image"),
        ("disp_occ_0/000003_10.png", "stored unscaled (x1?)"),
        ("disp_occ_0/000004_10.png", "stored x16"),
        ("disp_occ_0/000005_10.png", "saturated at 65535"),
    ]
    assert len(lines) == len(expected) + 1
    for line, (file, problem) in zip(lines, expected):
        assert file in line and problem in line, line
    assert lines[-1].endswith("6 problem(s)")
    report = json.loads((tmp_path / "out" / "check_data.json").read_text())
    assert report["frames"] == 6 and len(report["problems"]) == 6


def test_clean_dataset_passes(tmp_path, capsys):
    kitti(tmp_path, n=2)
    cfg = revlight.compose(["task=check_data", "data=kitti2015", f"data.root={tmp_path}",
                            f"output_dir={tmp_path / 'out'}"])
    assert run(cfg) == []
    assert "checked 2 frame(s)" in capsys.readouterr().out


def test_encoding_heuristics_on_plausible_maps():
    x = np.linspace(1, 60, 300, dtype=np.float32)
    assert encoding_problem(np.tile(x, (5, 1)), width=384) is None
    assert encoding_problem(np.zeros((4, 4), np.float32), width=384) is None
    assert "more than the image width" in encoding_problem(np.full((4, 4), 200.0), width=150)


def test_cli_reports_bad_data_in_one_line(tmp_path):
    base, _ = kitti(tmp_path, n=1)
    (base / "image_2" / "000000_10.png").write_bytes(b"broken")
    (tmp_path / "pred").mkdir()
    result = subprocess.run(
        [sys.executable, "-m", "revlight", f"hydra.run.dir={tmp_path / 'run'}", "task=evaluate",
         "data=kitti2015", f"data.root={tmp_path}", f"predictions={tmp_path / 'pred'}"],
        capture_output=True, text=True, timeout=120)
    assert result.returncode == 1
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert errors == [f"error: {base / 'image_2' / '000000_10.png'}: unreadable or corrupt image "
                      f"(6 bytes; expected an image)"]
    assert "Traceback" not in result.stderr
