"""Dataset trees shaped like the real datasets (revlight.data.layouts), read by the readers."""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np
import pytest

import revlight
from revlight.data import io, layouts
from revlight.data.io import DataError
from revlight.data.module import dataset_from_config
from revlight.data.splits import read_split, write_split
from revlight.testing import check_dataset

H, W = layouts.KITTI_SIZE
N_RAW = 4


def quantised(disparity: np.ndarray) -> np.ndarray:
    """What a 16-bit PNG of round(d x 256) gives back."""
    return (np.round(disparity.astype(np.float64) * 256) / 256).astype(np.float32)


def hwc(tensor) -> np.ndarray:
    return tensor.permute(1, 2, 0).numpy()


def warp(right: np.ndarray, disparity: np.ndarray) -> np.ndarray:
    """The right image (C x H x W) sampled at x - d, linearly: the left view where d is right."""
    height, width = disparity.shape
    x = np.arange(width)[None, :] - disparity
    x0 = np.clip(np.floor(x).astype(int), 0, width - 2)
    a = np.clip(x - x0, 0.0, 1.0)
    rows = np.arange(height)[:, None]
    return right[:, rows, x0] * (1 - a) + right[:, rows, x0 + 1] * a


def ncc(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    """Zero-mean normalised cross-correlation of two C x H x W images over ``mask``: blind to
    the per-view gain and bias of the renderings."""
    a, b = a[:, mask], b[:, mask]
    a, b = a - a.mean(1, keepdims=True), b - b.mean(1, keepdims=True)
    return float((a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum()))


@pytest.fixture(scope="module")
def raw_root(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("data") / "kitti_raw"
    layouts.write_kitti_raw(root, n_frames=N_RAW)
    return root


# -- KITTI raw -----------------------------------------------------------------------------


def test_kitti_raw_is_the_splits_first_frames_and_loads_with_the_documented_config(
        raw_root, monkeypatch):
    first = read_split("kitti_raw_train")[:N_RAW]
    expected = [f"{Path(drive).name}_{index:010d}" for drive, index in first]
    assert layouts.write_kitti_raw(raw_root, n_frames=N_RAW) == expected
    for drive, index in first:
        for folder, suffix in (("image_02", "png"), ("image_03", "png"),
                               ("velodyne_points", "bin")):
            assert (raw_root / drive / folder / "data" / f"{index:010d}.{suffix}").is_file()
    date = raw_root / first[0][0].split("/")[0]
    assert (date / "calib_cam_to_cam.txt").is_file() and (date / "calib_velo_to_cam.txt").is_file()
    # The docstring's config: REVLIGHT_DATA finds the folder, data.limit loads it.
    monkeypatch.setenv("REVLIGHT_DATA", str(raw_root.parent))
    cfg = revlight.compose(["data=kitti_raw", f"data.limit={N_RAW}"])
    dataset = dataset_from_config(cfg.data)
    assert dataset.ids == expected and dataset.split == "kitti_raw_train"
    # split=all finds exactly the same frames.
    assert revlight.build("dataset", "kitti_raw", root=str(raw_root), split="all").ids == expected
    summary = check_dataset(dataset)
    assert summary["keys"] == ["left", "lidar", "meta", "right"] and summary["size"] == (H, W)
    sample = dataset[1]
    truth = layouts.render_scene("kitti_raw", first[1][0], first[1][1], height=H, width=W)
    np.testing.assert_allclose(hwc(sample["left"]), truth["left"], atol=0.5 / 255 + 1e-6)
    np.testing.assert_allclose(hwc(sample["right"]), truth["right"], atol=0.5 / 255 + 1e-6)


def test_kitti_raw_limit_reads_the_splits_first_frames_and_names_a_missing_one(raw_root):
    ids = layouts.write_kitti_raw(raw_root, n_frames=N_RAW)
    # data.limit=N lists only the split's first N frames: the tree holds them all
    assert revlight.build("dataset", "kitti_raw", root=str(raw_root), limit=N_RAW).ids == ids
    first = read_split("kitti_raw_train")[N_RAW]
    missing = raw_root / first[0] / "image_02" / "data" / f"{first[1]:010d}.png"
    message = (f"{missing}: no such file, and 0 more of the {N_RAW + 1} frames of "
               f"split 'kitti_raw_train' are missing under {raw_root} "
               "(data.skip_missing=true leaves them out)")
    with pytest.raises(DataError, match=re.escape(message)):
        revlight.build("dataset", "kitti_raw", root=str(raw_root), limit=N_RAW + 1)


def test_kitti_raw_a_missing_frame_of_a_split_file_is_named(tmp_path):
    split = tmp_path / "first.txt"
    frames = read_split("kitti_raw_train")[:3]
    write_split(split, frames)
    root = tmp_path / "kitti_raw"
    ids = layouts.write_kitti_raw(root, n_frames=3, split=str(split))
    assert revlight.build("dataset", "kitti_raw", root=str(root), split=str(split)).ids == ids
    drive, index = frames[1]
    gone = root / drive / "image_02" / "data" / f"{index:010d}.png"
    gone.unlink()
    with pytest.raises(DataError, match=re.escape(f"{gone}: no such file, and 0 more of the 3 "
                                                  f"frames of split '{split}' are missing")):
        revlight.build("dataset", "kitti_raw", root=str(root), split=str(split))
    kept = revlight.build("dataset", "kitti_raw", root=str(root), split=str(split),
                          skip_missing=True)
    assert kept.ids == [ids[0], ids[2]]


def test_kitti_raw_calibration_and_velodyne(raw_root):
    drive, index = read_split("kitti_raw_train")[0]
    date = raw_root / drive.split("/")[0]
    text = (date / "calib_cam_to_cam.txt").read_text()
    # KITTI's format: '%e' numbers, every camera's keys.
    assert re.search(r"^P_rect_02: (-?\d\.\d{6}e[+-]\d\d ?){12}$", text, re.MULTILINE)
    cam = io.read_kitti_calib(date / "calib_cam_to_cam.txt")
    velo = io.read_kitti_calib(date / "calib_velo_to_cam.txt")
    for camera in range(4):
        for key in ("S", "K", "D", "R", "T", "S_rect", "R_rect", "P_rect"):
            assert f"{key}_0{camera}" in cam
    assert cam["S_rect_02"].tolist() == [W, H]
    focal, baseline = io.kitti_focal_baseline(cam)
    assert focal == layouts.focal_for(W) == pytest.approx(W * 721.5377 / 1242, abs=1e-3)
    assert baseline == pytest.approx(0.54, abs=1e-6)
    rotation = velo["R"].reshape(3, 3)
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-5)

    truth = layouts.render_scene("kitti_raw", drive, index, height=H, width=W)
    scan = io.read_velodyne(raw_root / drive / "velodyne_points" / "data" / f"{index:010d}.bin")
    seen = truth["lidar"] > 0
    assert scan.shape[0] > 2 * seen.sum()  # most of a 360-degree scan is out of view
    assert (scan[:, 0] < 0).any() and ((scan[:, 3] >= 0) & (scan[:, 3] <= 1)).all()
    depth, disparity = io.project_velodyne(scan, velo, cam, H, W)
    assert np.array_equal(disparity > 0, seen)  # one point per LiDAR pixel, the rest dropped
    np.testing.assert_allclose(disparity, truth["lidar"], atol=1 / 256)
    np.testing.assert_allclose(depth[seen], focal * baseline / truth["lidar"][seen], rtol=1e-5)
    # The reader's sample has the same map, and it is the scene's disparity where the LiDAR
    # sees what the camera sees (it sits 0.27 m behind: a few points bleed through edges).
    sample = revlight.build("dataset", "kitti_raw", root=str(raw_root), split="all")[0]
    np.testing.assert_allclose(sample["lidar"][0].numpy(), truth["lidar"], atol=1 / 256)
    error = np.abs(truth["lidar"][seen] - truth["disp_occ"][seen])
    assert np.median(error) < 0.1 and (error < 1).mean() > 0.9


# -- KITTI 2015 ----------------------------------------------------------------------------


def test_kitti2015_training_ground_truth_is_exact_and_testing_has_none(tmp_path):
    root = tmp_path / "kitti2015"
    written = layouts.write_kitti2015(root, n_train=3, n_test=2)
    assert written == {"training": ["000000_10", "000001_10", "000002_10"],
                       "testing": ["000000_10", "000001_10"]}
    training = revlight.build("dataset", "kitti2015", root=str(root), split="training")
    assert training.ids == written["training"]  # the _11 frames are not samples
    assert (root / "training" / "image_2" / "000002_11.png").is_file()
    assert check_dataset(training)["keys"] == ["gt", "gt_noc", "left", "meta", "obj", "right"]
    for index, sample in enumerate(training):
        truth = layouts.render_scene("kitti2015", "training", index, height=H, width=W)
        assert sample["gt"].shape == (1, H, W)
        np.testing.assert_array_equal(sample["gt"][0].numpy(), quantised(truth["gt"]))
        np.testing.assert_array_equal(sample["gt_noc"][0].numpy(), quantised(truth["gt_noc"]))
        assert np.abs(sample["gt"][0].numpy() - truth["disp_occ"])[truth["gt"] > 0].max() <= 1 / 512
        assert (sample["gt"][0].numpy()[truth["surface"] == 0] == 0).all()  # no sky truth
        assert (sample["gt_noc"] <= sample["gt"]).all() and (sample["gt_noc"] < sample["gt"]).any()
        np.testing.assert_array_equal(sample["obj"][0].numpy(), truth["obj_map"] > 0)
        np.testing.assert_allclose(hwc(sample["left"]), truth["left"], atol=0.5 / 255 + 1e-6)
        assert sample["meta"]["focal"] == layouts.focal_for(W)
        assert sample["meta"]["baseline"] == pytest.approx(0.54, abs=1e-6)
        assert float(sample["gt"].max()) < W / 4  # sane stereo: far below the width
    obj = io.read_raw_image(root / "training" / "obj_map" / "000000_10.png", "an object map")
    assert obj.dtype == np.uint8 and obj.ndim == 2 and obj.max() >= 1
    assert sorted(np.unique(obj)) == sorted(np.unique(
        layouts.render_scene("kitti2015", "training", 0, height=H, width=W)["obj_map"]))
    testing = revlight.build("dataset", "kitti2015", root=str(root), split="testing")
    sample = testing[1]
    assert set(sample) == {"left", "right", "meta"}
    assert sample["meta"]["focal"] == layouts.focal_for(W)  # from calib_cam_to_cam/000001.txt
    assert (root / "testing" / "calib_cam_to_cam" / "000001.txt").is_file()
    assert not (root / "testing" / "disp_occ_0").exists()


# -- DrivingStereo, Middlebury, ETH3D ------------------------------------------------------


def test_drivingstereo_sequences_of_jpegs(tmp_path):
    height, width = layouts.DRIVINGSTEREO_SIZE
    ids = layouts.write_drivingstereo(tmp_path, n_frames=3, split="train", n_sequences=2)
    sequences = sorted(p.name for p in (tmp_path / "train-left-image").iterdir())
    assert sequences == ["2018-07-09-16-11-56", "2018-07-10-16-18-56"]
    assert ids == ["2018-07-09-16-11-56_2018-07-09-16-11-56-002",
                   "2018-07-09-16-11-56_2018-07-09-16-11-56-102",
                   "2018-07-10-16-18-56_2018-07-10-16-18-56-002"]
    left = tmp_path / "train-left-image" / sequences[0] / f"{ids[0]}.jpg"
    assert left.read_bytes()[:2] == b"\xff\xd8"  # a real JPEG
    dataset = revlight.build("dataset", "drivingstereo", root=str(tmp_path), split="train")
    assert dataset.ids == ids
    assert check_dataset(dataset)["size"] == (height, width)
    sample = dataset[2]
    truth = layouts.render_scene("drivingstereo", f"train/{sequences[1]}", 0, height=height,
                                 width=width)
    np.testing.assert_array_equal(sample["gt"][0].numpy(), quantised(truth["gt"]))
    assert np.abs(hwc(sample["left"]) - truth["left"]).mean() < 0.02  # JPEG at quality 95
    assert sample["meta"]["focal"] == 0.0  # DrivingStereo has no calibration the reader reads


def test_middlebury_pfm_ground_truth_masks_and_calibration(tmp_path):
    height, width = layouts.MIDDLEBURY_SIZE
    root = tmp_path / "MiddEval3"
    ids = layouts.write_middlebury(root, n_scenes=2)
    assert ids == ["Adirondack", "ArtL"]
    dataset = revlight.build("dataset", "middlebury", root=str(root))
    assert dataset.ids == ids and check_dataset(dataset)["size"] == (height, width)
    scene = root / "trainingQ" / "ArtL"
    raw = io.read_pfm(scene / "disp0GT.pfm")
    truth = layouts.render_scene("middlebury", "trainingQ", 1, height=height, width=width)
    assert np.isinf(raw[truth["gt"] == 0]).all() and (truth["gt"] == 0).any()
    sample = dataset[1]
    np.testing.assert_array_equal(sample["gt"][0].numpy(), truth["gt"])  # float32, exact
    np.testing.assert_array_equal(sample["gt_noc"][0].numpy(), truth["gt_noc"])
    mask = io.read_raw_image(scene / "mask0nocc.png", "a mask")
    assert set(np.unique(mask)) <= {0, 128, 255} and (mask == 128).any()
    calib = io.read_middlebury_calib(scene / "calib.txt")
    assert calib["focal"] == layouts.focal_for(width) and calib["baseline_m"] == 0.54
    assert (calib["width"], calib["height"]) == (width, height) and calib["doffs"] == 0
    assert calib["ndisp"] > truth["gt"].max() and calib["ndisp"] % 16 == 0
    assert (sample["meta"]["focal"], sample["meta"]["baseline"]) == (calib["focal"], 0.54)
    layouts.write_middlebury(root, n_scenes=1, split="testQ")
    test = revlight.build("dataset", "middlebury", root=str(root), split="testQ")
    assert set(test[0]) == {"left", "right", "meta"}


@pytest.mark.parametrize("separate_gt", [False, True])
def test_eth3d_grey_scenes(tmp_path, separate_gt):
    height, width = layouts.ETH3D_SIZE
    ids = layouts.write_eth3d(tmp_path, n_scenes=2, separate_gt=separate_gt)
    assert ids == ["delivery_area_1l", "delivery_area_1s"]
    gt_dir = tmp_path / ("two_view_training_gt" if separate_gt else "two_view_training") / ids[0]
    assert (gt_dir / "disp0GT.pfm").is_file() and (gt_dir / "mask0nocc.png").is_file()
    image = io.read_raw_image(tmp_path / "two_view_training" / ids[0] / "im0.png", "an image")
    assert image.ndim == 2 and image.dtype == np.uint8  # grey, as ETH3D's
    dataset = revlight.build("dataset", "eth3d", root=str(tmp_path))
    assert dataset.ids == ids and check_dataset(dataset)["size"] == (height, width)
    sample = dataset[0]
    assert (sample["left"][0] == sample["left"][2]).all()
    truth = layouts.render_scene("eth3d", "two_view_training", 0, height=height, width=width)
    np.testing.assert_array_equal(sample["gt"][0].numpy(), truth["gt"])
    np.testing.assert_array_equal(sample["gt_noc"][0].numpy(), truth["gt_noc"])
    assert sample["meta"]["focal"] == layouts.focal_for(width)
    assert sample["meta"]["baseline"] == 0.54


# -- every tree ----------------------------------------------------------------------------

CASES = {  # name -> (writer arguments, dataset arguments, (dataset part, index) of sample 0)
    "kitti_raw": ({"n_frames": 2}, {"split": "all"},
                  ("2011_09_26/2011_09_26_drive_0001_sync", 0)),
    "kitti2015": ({"n_train": 2, "n_test": 0}, {"split": "training"}, ("training", 0)),
    "drivingstereo": ({"n_frames": 2, "n_sequences": 1}, {},
                      ("test/2018-07-09-16-11-56", 0)),
    "middlebury": ({"n_scenes": 2}, {}, ("trainingQ", 0)),
    "eth3d": ({"n_scenes": 2}, {}, ("two_view_training", 0)),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_right_view_warped_by_the_ground_truth_matches_the_left(tmp_path, name):
    sizes, arguments, (part, index) = CASES[name]
    layouts.write_tree(name, tmp_path, **sizes)
    sample = revlight.build("dataset", name, root=str(tmp_path), **arguments)[0]
    left, right = sample["left"].numpy(), sample["right"].numpy()
    height, width = left.shape[1:]
    truth = layouts.render_scene(name, part, index, height=height, width=width)
    disparity, visible = truth["gt_noc"], truth["gt_noc"] > 0
    assert visible.mean() > 0.4
    matched = ncc(left, warp(right, disparity), visible)
    assert matched > 0.9
    # The match is the ground truth's: 2 px off, or no shift at all, matches clearly worse.
    assert matched > ncc(left, warp(right, disparity + 2), visible) + 0.05
    assert matched > ncc(left, right, visible) + 0.1


def test_write_tree_dispatches_by_name_and_knows_the_datasets():
    assert set(layouts.LAYOUTS) <= set(revlight.available("dataset"))
    with pytest.raises(ValueError, match=r"no dataset tree 'kitti15'; known: kitti_raw, "
                                         r"kitti2015, .*did you mean kitti2015\?"):
        layouts.write_tree("kitti15", "unused")
    with pytest.raises(ValueError, match="n_frames must be an integer >= 0"):
        layouts.write_tree("kitti_raw", "unused", n_frames=-1)
    with pytest.raises(ValueError, match="fewer than n_frames"):
        layouts.write_kitti_raw("unused", n_frames=10**6)


def test_write_all_under_revlight_data(tmp_path, monkeypatch):
    small = {"kitti_raw": {"n_frames": 1}, "kitti2015": {"n_train": 1, "n_test": 1},
             "drivingstereo": {"n_frames": 1}, "middlebury": {"n_scenes": 1},
             "eth3d": {"n_scenes": 1}}
    folders = layouts.write_all(tmp_path, sizes=small)
    assert set(folders) == set(layouts.LAYOUTS)
    monkeypatch.setenv("REVLIGHT_DATA", str(tmp_path))
    for name, folder in folders.items():
        # kitti_raw: split=all here, the shipped split's slower listing is tested above
        extra = ["data.split=all"] if name == "kitti_raw" else []
        cfg = revlight.compose([f"data={name}", *extra])
        assert Path(cfg.data.root) == folder == tmp_path / layouts.LAYOUTS[name].folder
        dataset = dataset_from_config(cfg.data)
        assert len(dataset) == 1 and check_dataset(dataset)["len"] == 1
        # the config's facts are the dataset's own
        assert dataset.max_disp == cfg.data.max_disp
        assert dataset.mcn_size == (None if cfg.data.mcn_size is None else list(cfg.data.mcn_size))


def test_seeds_give_the_same_or_other_scenes(tmp_path):
    layouts.write_kitti2015(tmp_path / "a", n_train=1, n_test=0, seed=3)
    layouts.write_kitti2015(tmp_path / "b", n_train=1, n_test=0, seed=3)
    layouts.write_kitti2015(tmp_path / "c", n_train=1, n_test=0, seed=4)
    files = [p / "training" / "disp_occ_0" / "000000_10.png" for p in
             (tmp_path / "a", tmp_path / "b", tmp_path / "c")]
    assert files[0].read_bytes() == files[1].read_bytes() != files[2].read_bytes()
    left = cv2.imread(str(tmp_path / "a" / "training" / "image_2" / "000000_10.png"))
    assert left.shape == (H, W, 3)


def test_middlebury_weights_five_training_scenes_half_and_eth3d_none(tmp_path):
    root = tmp_path / "MiddEval3"
    names = layouts.write_middlebury(root, n_scenes=7)
    dataset = revlight.build("dataset", "middlebury", root=str(root))
    weights = {name: dataset[i]["meta"]["weight"] for i, name in enumerate(names)}
    assert weights["PianoL"] == 0.5 and weights["Piano"] == 1.0 and weights["Adirondack"] == 1.0
    eth = tmp_path / "eth3d"
    layouts.write_eth3d(eth, n_scenes=2)
    assert {revlight.build("dataset", "eth3d", root=str(eth))[i]["meta"]["weight"]
            for i in range(2)} == {1.0}
