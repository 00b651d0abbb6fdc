"""Dataset readers on tiny folders in each dataset's real layout, and the batch contract."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

import revlight
from revlight.data import io
from revlight.data.batch import check_batch, check_sample
from revlight.data.io import DataError

H, W = 12, 20
KITTI_CALIB = """calib_time: 09-Jan-2012 13:57:47
P_rect_02: 7.215377e+02 0.000000e+00 6.095593e+02 4.485728e+01 0.000000e+00 7.215377e+02 1.728540e+02 2.163791e-01 0.000000e+00 0.000000e+00 1.000000e+00 2.745884e-03
P_rect_03: 7.215377e+02 0.000000e+00 6.095593e+02 -3.395242e+02 0.000000e+00 7.215377e+02 1.728540e+02 2.199936e+00 0.000000e+00 0.000000e+00 1.000000e+00 2.729905e-03
"""


def image(seed: int, size=(H, W)) -> np.ndarray:
    return np.random.default_rng(seed).random((*size, 3)).astype(np.float32)


def disparity(seed: int, size=(H, W)) -> np.ndarray:
    d = np.random.default_rng(seed).uniform(1, 30, size).astype(np.float32)
    d[0, :3] = 0  # some invalid pixels
    return np.round(d * 256) / 256  # representable exactly in the PNG


def kitti2015(root: Path, split: str = "training", ids=("000000_10", "000001_10"), gt=True):
    base = root / split
    for i, stem in enumerate(ids):
        io.write_image(base / "image_2" / f"{stem}.png", image(i))
        io.write_image(base / "image_3" / f"{stem}.png", image(i + 100))
        io.write_image(base / "image_2" / f"{stem[:6]}_11.png", image(i + 50))  # no ground truth
        if gt:
            io.write_disparity(base / "disp_occ_0" / f"{stem}.png", disparity(i))
            noc = disparity(i)
            noc[:, :4] = 0
            io.write_disparity(base / "disp_noc_0" / f"{stem}.png", noc)
            obj = np.zeros((H, W), np.uint8)
            obj[5:, 10:] = 2
            (base / "obj_map").mkdir(exist_ok=True)
            cv2.imwrite(str(base / "obj_map" / f"{stem}.png"), obj)
            io.atomic_write_text(base / "calib_cam_to_cam" / f"{stem[:6]}.txt", KITTI_CALIB)
    return root


def test_kitti2015_reads_frames_ground_truth_and_calibration(tmp_path):
    root = kitti2015(tmp_path / "kitti")
    dataset = revlight.build("dataset", "kitti2015", root=str(root))
    assert dataset.ids == ["000000_10", "000001_10"]  # the _11 frames are not samples
    sample = dataset[1]
    check_sample(sample)
    assert set(sample) == {"left", "right", "gt", "gt_noc", "obj", "meta"}
    np.testing.assert_allclose(sample["left"].permute(1, 2, 0).numpy(), image(1), atol=1 / 255)
    np.testing.assert_array_equal(sample["gt"][0].numpy(), disparity(1))
    assert (sample["gt_noc"][0, :, :4] == 0).all() and sample["obj"][0, 6, 12].item()
    assert not sample["obj"][0, 0, 0].item()
    meta = sample["meta"]
    assert meta["id"] == "000001_10" and meta["dataset"] == "kitti2015"
    assert meta["focal"] == pytest.approx(721.5377)
    assert meta["baseline"] == pytest.approx(0.5327, abs=1e-3)
    assert (meta["height"], meta["width"]) == (H, W)


def test_kitti2015_testing_split_has_no_ground_truth(tmp_path):
    root = kitti2015(tmp_path / "kitti", split="testing", gt=False)
    sample = revlight.build("dataset", "kitti2015", root=str(root), split="testing")[0]
    assert set(sample) == {"left", "right", "meta"}
    assert sample["meta"]["focal"] == 0.0


def test_kitti2012_layout(tmp_path):
    base = tmp_path / "training"
    io.write_image(base / "colored_0" / "000000_10.png", image(0))
    io.write_image(base / "colored_1" / "000000_10.png", image(1))
    io.write_disparity(base / "disp_occ" / "000000_10.png", disparity(0))
    io.write_disparity(base / "disp_noc" / "000000_10.png", disparity(0))
    calib = KITTI_CALIB.replace("P_rect_02", "P2").replace("P_rect_03", "P3")
    io.atomic_write_text(base / "calib" / "000000.txt", calib)
    sample = revlight.build("dataset", "kitti2012", root=str(tmp_path))[0]
    assert set(sample) == {"left", "right", "gt", "gt_noc", "meta"}
    assert sample["meta"]["focal"] == pytest.approx(721.5377)


def test_middlebury_pfm_ground_truth_and_noc_mask(tmp_path):
    scene = tmp_path / "MiddEval3" / "trainingQ" / "Adirondack"
    io.write_image(scene / "im0.png", image(0))
    io.write_image(scene / "im1.png", image(1))
    gt = np.random.default_rng(0).uniform(5, 60, (H, W)).astype(np.float32)
    gt[2, 2] = np.inf  # no ground truth there
    io.write_pfm(scene / "disp0GT.pfm", gt)
    mask = np.full((H, W), 255, np.uint8)
    mask[:, :5] = 128  # occluded
    cv2.imwrite(str(scene / "mask0nocc.png"), mask)
    io.atomic_write_text(scene / "calib.txt", "cam0=[1000 0 10; 0 1000 6; 0 0 1]\n"
                         "cam1=[1000 0 12; 0 1000 6; 0 0 1]\ndoffs=2\nbaseline=100.5\n"
                         f"width={W}\nheight={H}\nndisp=64\n")
    dataset = revlight.build("dataset", "middlebury", root=str(tmp_path / "MiddEval3"))
    sample = dataset[0]
    check_sample(sample)
    assert sample["meta"]["id"] == "Adirondack"
    assert sample["gt"][0, 2, 2] == 0  # inf -> invalid
    np.testing.assert_allclose(sample["gt"][0, 5, 7].item(), gt[5, 7], rtol=1e-6)
    assert (sample["gt_noc"][0, :, :5] == 0).all()
    assert torch.equal(sample["gt_noc"][0, :, 5:], sample["gt"][0, :, 5:])
    assert sample["meta"]["focal"] == pytest.approx(1000)
    assert sample["meta"]["baseline"] == pytest.approx(0.1005)


def test_eth3d_grey_images_and_separate_ground_truth(tmp_path):
    scene = tmp_path / "two_view_training" / "delivery_area_1l"
    grey = (np.random.default_rng(0).random((H, W)) * 255).astype(np.uint8)
    scene.mkdir(parents=True)
    cv2.imwrite(str(scene / "im0.png"), grey)
    cv2.imwrite(str(scene / "im1.png"), grey)
    gt_dir = tmp_path / "two_view_training_gt" / "delivery_area_1l"
    io.write_pfm(gt_dir / "disp0GT.pfm", np.full((H, W), 7.5, np.float32))
    cv2.imwrite(str(gt_dir / "mask0nocc.png"), np.full((H, W), 255, np.uint8))
    sample = revlight.build("dataset", "eth3d", root=str(tmp_path))[0]
    assert sample["left"].shape == (3, H, W)
    assert torch.equal(sample["left"][0], sample["left"][2])
    assert (sample["gt"] == 7.5).all() and (sample["gt_noc"] == 7.5).all()


def test_drivingstereo_sequences(tmp_path):
    for seq, stem in (("2018-07-09-16-11-56", "a"), ("2018-07-10-09-54-03", "b")):
        for side in ("left", "right"):
            path = tmp_path / f"train-{side}-image" / seq / f"{stem}.jpg"
            path.parent.mkdir(parents=True)
            cv2.imwrite(str(path), (image(1) * 255).astype(np.uint8))
        io.write_disparity(tmp_path / "train-disparity-map" / seq / f"{stem}.png", disparity(2))
    dataset = revlight.build("dataset", "drivingstereo", root=str(tmp_path), split="train")
    assert dataset.ids == ["a", "b"]
    np.testing.assert_array_equal(dataset[1]["gt"][0].numpy(), disparity(2))


def folder_dataset(root: Path, n=3, gt_for=(0, 1, 2)) -> Path:
    for i in range(n):
        io.write_image(root / "left" / f"f{i}.png", image(i))
        io.write_image(root / "right" / f"f{i}.png", image(i + 10))
        if i in gt_for:
            io.write_disparity(root / "gt" / f"f{i}.png", disparity(i))
    return root


def test_folder_dataset_and_missing_ground_truth_frames(tmp_path):
    root = folder_dataset(tmp_path, gt_for=(0, 2))
    dataset = revlight.build("dataset", "folder", root=str(root), gt="gt", focal=700.0,
                             baseline=0.5)
    assert dataset.ids == ["f0", "f1", "f2"]
    assert (dataset[1]["gt"] == 0).all()  # no file: an all-invalid map, same keys
    batch = next(iter(DataLoader(dataset, batch_size=3)))
    check_batch(batch)
    assert batch["left"].shape == (3, 3, H, W) and batch["meta"]["id"] == ["f0", "f1", "f2"]
    assert batch["meta"]["focal"].tolist() == [700.0] * 3


def test_folder_dataset_missing_right_image_named(tmp_path):
    root = folder_dataset(tmp_path)
    (root / "right" / "f1.png").unlink()
    with pytest.raises(DataError, match=r"right: no right image for 1 left image\(s\): f1.png"):
        revlight.build("dataset", "folder", root=str(root))


def test_a_split_without_frames_names_the_splits_the_layout_and_a_root_too_deep(tmp_path):
    root = kitti2015(tmp_path / "kitti")
    with pytest.raises(DataError, match=r"no kitti2015 frames found for split 'train'; data.split "
                                        r"must be one of training, testing; expected "
                                        r"<data.root>/<split>/image_2/<id>_10.png"):
        revlight.build("dataset", "kitti2015", root=str(root), split="train")
    with pytest.raises(DataError, match=rf"data.root names a split folder: set "
                                        rf"data.root={root} data.split=training"):
        revlight.build("dataset", "kitti2015", root=str(root / "training"))
    (tmp_path / "mid" / "trainingQ").mkdir(parents=True)
    with pytest.raises(DataError, match=r"split 'training'; data.split must be one of trainingQ, "
                                        r"trainingH, trainingF, testQ, testH, testF; expected "
                                        r"<data.root>/<split>/<Scene>/im0.png"):
        revlight.build("dataset", "middlebury", root=str(tmp_path / "mid"), split="training")


def test_clear_errors_name_the_file(tmp_path):
    root = kitti2015(tmp_path / "kitti")
    base = root / "training"
    with pytest.raises(DataError, match="dataset folder not found"):
        revlight.build("dataset", "kitti2015", root=str(tmp_path / "nowhere"))
    with pytest.raises(DataError, match="no kitti2015 frames found for split 'testing'"):
        revlight.build("dataset", "kitti2015", root=str(root), split="testing")
    dataset = revlight.build("dataset", "kitti2015", root=str(root))
    # A size mismatch between left and right.
    io.write_image(base / "image_3" / "000000_10.png", image(0, size=(H, W + 2)))
    with pytest.raises(DataError) as info:
        dataset[0]
    message = str(info.value)
    assert str(base / "image_3" / "000000_10.png") in message
    assert f"size {W + 2}x{H} differs from the left image" in message
    assert "\n" not in message
    # A corrupt PNG.
    (base / "image_2" / "000001_10.png").write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    with pytest.raises(DataError, match=r"000001_10.png: unreadable or corrupt image"):
        dataset[1]
    # A missing right image.
    (base / "image_3" / "000000_10.png").unlink()
    with pytest.raises(DataError, match=r"image_3/000000_10.png: no such file"):
        dataset[0]


def test_truncated_pfm_ground_truth(tmp_path):
    root = folder_dataset(tmp_path, n=1, gt_for=())
    io.write_pfm(root / "gt" / "f0.pfm", np.ones((H, W), np.float32))
    data = (root / "gt" / "f0.pfm").read_bytes()
    (root / "gt" / "f0.pfm").write_bytes(data[:-40])
    dataset = revlight.build("dataset", "folder", root=str(root), gt="gt")
    with pytest.raises(DataError, match=r"f0.pfm: truncated"):
        dataset[0]


def test_proxies_join_samples(tmp_path):
    root = folder_dataset(tmp_path / "d", n=2)
    proxies = tmp_path / "proxies"
    io.write_disparity(proxies / "f0.png", disparity(5))
    with pytest.raises(DataError, match="proxy folder not found"):
        revlight.build("dataset", "folder", root=str(root), proxies=str(tmp_path / "none"))
    dataset = revlight.build("dataset", "folder", root=str(root), proxies=str(proxies))
    np.testing.assert_array_equal(dataset[0]["proxy"][0].numpy(), disparity(5))
    with pytest.raises(DataError, match=r"proxies/f1.png: no proxy for frame 'f1'"):
        dataset[1]


def test_batch_contract_rejects_bad_samples():
    good = {"left": torch.zeros(3, 4, 5), "right": torch.zeros(3, 4, 5),
            "gt": torch.zeros(1, 4, 5),
            "meta": {"id": "x", "dataset": "d", "split": "s", "focal": 0.0, "baseline": 0.0,
                     "height": 4, "width": 5}}
    check_sample(good)
    with pytest.raises(ValueError, match=r"sample 'x': 'gt' must be 1 x 4 x 5, got \(1, 4, 6\)"):
        check_sample({**good, "gt": torch.zeros(1, 4, 6)})
    with pytest.raises(ValueError, match="'obj' must be torch.bool"):
        check_sample({**good, "obj": torch.zeros(1, 4, 5)})
    with pytest.raises(ValueError, match="unknown key 'depth'"):
        check_sample({**good, "depth": torch.zeros(1, 4, 5)})
    with pytest.raises(ValueError, match="meta lacks focal"):
        check_sample({**good, "meta": {"id": "x", "dataset": "d", "split": "s", "baseline": 0,
                                       "height": 4, "width": 5}})
