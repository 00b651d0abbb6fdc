"""KITTI raw: drives, velodyne projected to disparity, calibration, split lists."""

from __future__ import annotations

import numpy as np
import pytest

import revlight
from revlight.data import io
from revlight.data.io import DataError

H, W, F, B, CX, CY = 20, 40, 50.0, 0.5, 20.0, 10.0


def kitti_raw(root, frames=(0, 1, 2)):
    date = root / "2011_09_26"
    drive = date / "2011_09_26_drive_0001_sync"
    rng = np.random.default_rng(0)
    for i in frames:
        io.write_image(drive / "image_02" / "data" / f"{i:010d}.png", rng.random((H, W, 3)))
        io.write_image(drive / "image_03" / "data" / f"{i:010d}.png", rng.random((H, W, 3)))
        # Velodyne axes: x forward, y left, z up. One point 10 m ahead on the optical axis,
        # one 5 m ahead and 1 m to the left, one behind the car.
        points = np.array([[10, 0, 0, 1], [5, 1, 0, 1], [-4, 0, 0, 1]], np.float32)
        path = drive / "velodyne_points" / "data" / f"{i:010d}.bin"
        path.parent.mkdir(parents=True, exist_ok=True)
        points.tofile(path)
    p2 = f"{F} 0 {CX} 0 0 {F} {CY} 0 0 0 1 0"
    p3 = f"{F} 0 {CX} {-F * B} 0 {F} {CY} 0 0 0 1 0"
    io.atomic_write_text(date / "calib_cam_to_cam.txt",
                         f"calib_time: 09-Jan-2012 13:57:47\nR_rect_00: 1 0 0 0 1 0 0 0 1\n"
                         f"P_rect_02: {p2}\nP_rect_03: {p3}\n")
    io.atomic_write_text(date / "calib_velo_to_cam.txt",
                         "R: 0 -1 0 0 0 -1 1 0 0\nT: 0 0 0\n")
    return root


def test_drives_are_found_and_velodyne_projected(tmp_path):
    root = kitti_raw(tmp_path)
    dataset = revlight.build("dataset", "kitti_raw", root=str(root), split="all")
    assert dataset.ids == [f"2011_09_26_drive_0001_sync_{i:010d}" for i in range(3)]
    sample = dataset[0]
    assert set(sample) == {"left", "right", "lidar", "meta"}
    assert sample["meta"]["focal"] == pytest.approx(F)
    assert sample["meta"]["baseline"] == pytest.approx(B)
    lidar = sample["lidar"][0]
    assert lidar[int(CY), int(CX)].item() == pytest.approx(F * B / 10, abs=1 / 256)
    # 1 m to the left at 5 m: x = cx - f * 1 / 5.
    assert lidar[int(CY), int(CX - F / 5)].item() == pytest.approx(F * B / 5, abs=1 / 256)
    assert (lidar > 0).sum() == 2  # the point behind the car is dropped


def test_split_file_and_missing_frames(tmp_path):
    root = kitti_raw(tmp_path / "raw", frames=(0, 2))
    split = tmp_path / "split.txt"
    lines = [f"2011_09_26/2011_09_26_drive_0001_sync/image_02/data/{i:010d} "
             f"2011_09_26/2011_09_26_drive_0001_sync/image_03/data/{i:010d}" for i in (0, 1, 2)]
    split.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match=r"0000000001.png: no such file, and 0 more of the 3"):
        revlight.build("dataset", "kitti_raw", root=str(root), split=str(split))
    dataset = revlight.build("dataset", "kitti_raw", root=str(root), split=str(split),
                             skip_missing=True)
    assert [i[-1] for i in dataset.ids] == ["0", "2"]
