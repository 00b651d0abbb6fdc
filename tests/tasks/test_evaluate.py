"""task=evaluate on a dataset with exact ground truth: perfect and corrupted predictions."""

from __future__ import annotations

import json

import numpy as np
import pytest

import revlight
from revlight.app import run
from revlight.data import io
from revlight.data.io import DataError
from revlight.viz import INVALID, colorize_disparity, error_image

H, W = 10, 16


def dataset_with_predictions(root, corrupt=None):
    """Two frames: gt = 10 + x / 4 (exact in PNG16), noc = gt except the 2 left columns."""
    x = np.arange(W, dtype=np.float32)
    gt = np.broadcast_to(10 + x / 4, (H, W)).copy()
    noc = gt.copy()
    noc[:, :2] = 0
    rng = np.random.default_rng(0)
    for i in range(2):
        io.write_image(root / "left" / f"f{i}.png", rng.random((H, W, 3)))
        io.write_image(root / "right" / f"f{i}.png", rng.random((H, W, 3)))
        io.write_disparity(root / "gt" / f"f{i}.png", gt)
        io.write_disparity(root / "noc" / f"f{i}.png", noc)
        pred = gt.copy() if corrupt is None else corrupt(i, gt.copy())
        io.write_disparity(root / "pred" / f"f{i}.png", pred)
    return gt


def run_evaluate(tmp_path, extra=()):
    cfg = revlight.compose([
        "task=evaluate", "data=folder", f"data.root={tmp_path}", "data.gt=gt",
        "data.gt_noc=noc", "data.focal=100.0", "data.baseline=0.5",
        f"predictions={tmp_path / 'pred'}", f"output_dir={tmp_path / 'out'}", *extra])
    return run(cfg)


def test_ground_truth_as_prediction_scores_perfectly(tmp_path, capsys):
    dataset_with_predictions(tmp_path)
    results = run_evaluate(tmp_path)
    for region in ("all", "noc"):
        assert results[region]["epe"] == 0 and results[region]["d1"] == 0
        assert results[region]["bad1"] == 0 and results[region]["overlap"] == 100
        assert results[region]["abs_rel"] == pytest.approx(0, abs=1e-6)
    assert results["all"]["density"] == 100
    written = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert written["all"]["d1"] == 0 and set(written) == {"protocol", "all", "noc"}
    assert written["protocol"] == results["protocol"] == "network"  # the default
    table = (tmp_path / "out" / "metrics.md").read_text()
    assert table.startswith("|") and "noc" in table and "Protocol: network" in table
    assert "noc" in capsys.readouterr().out


def rows_off_and_half_missing(i, pred):
    """Frame 0: +4 px on the first 4 rows (4 * 16 = 64 of 160 pixels); frame 1: the right
    half (x >= 8) invalid, the rest exact."""
    if i == 0:
        pred[:4] += 4.0
    else:
        pred[:, 8:] = 0
    return pred


def test_known_corruption_gives_hand_computed_numbers(tmp_path):
    dataset_with_predictions(tmp_path, rows_off_and_half_missing)
    results = run_evaluate(tmp_path, ["task.protocol=proxy"])  # where the predictions are
    assert results["protocol"] == "proxy"
    allr, noc = results["all"], results["noc"]
    # All: frame 0 has 64 of 160 pixels off by 4 px (> 3 px and > 5% of at most 13.75 px).
    assert allr["d1"] == pytest.approx((40.0 + 0.0) / 2)
    assert allr["epe"] == pytest.approx((4 * 64 / 160 + 0.0) / 2)
    assert allr["bad3"] == pytest.approx(20.0) and allr["bad1"] == pytest.approx(20.0)
    assert allr["density"] == pytest.approx((100 + 50) / 2)
    assert allr["overlap"] == pytest.approx((100 + 50) / 2)
    # Noc: 14 columns; frame 0 has 4 * 14 = 56 of 140 pixels off; frame 1 keeps 6 of 14.
    assert noc["d1"] == pytest.approx((100 * 56 / 140 + 0) / 2)
    assert noc["overlap"] == pytest.approx((100 + 100 * 6 / 14) / 2)
    assert allr["valid"] == 160 + 80 and allr["correct"] == 160 + 80 - 64


def test_the_network_protocol_counts_the_missing_half_with_its_full_error(tmp_path):
    # As above, but every ground-truth pixel counts: frame 1's empty right half (gt 12 to
    # 13.75 px) is a D1 error everywhere, and its error is the ground truth.
    dataset_with_predictions(tmp_path, rows_off_and_half_missing)
    results = run_evaluate(tmp_path)
    allr, noc = results["all"], results["noc"]
    missing_error = H * sum(10 + x / 4 for x in range(8, W)) / (H * W)
    assert allr["d1"] == pytest.approx((40.0 + 50.0) / 2)
    assert allr["epe"] == pytest.approx((4 * 64 / 160 + missing_error) / 2)
    assert noc["d1"] == pytest.approx((100 * 56 / 140 + 100 * 8 / 14) / 2)
    assert allr["overlap"] == pytest.approx((100 + 50) / 2)
    assert allr["valid"] == 160 + 160 and allr["correct"] == 160 + 160 - 64 - 80
    # depth: the missing pixels count at the 80 m cap
    assert allr["abs_rel"] > 0


def test_pooled_metrics_and_viz(tmp_path):
    dataset_with_predictions(tmp_path, lambda i, p: p + 4.0 * (i == 0))
    results = run_evaluate(tmp_path, ["task.per_image=false", "task.save_viz=true"])
    assert results["all"]["d1"] == pytest.approx(50.0)
    # one sheet per frame: image, ground truth, prediction, error, legend (42), bar (28)
    for name in ("f0.png", "f1.png"):
        picture = io.read_image(tmp_path / "out" / "viz" / name)
        assert picture.shape == (4 * H + 42 + 28, W, 3)


def test_pfm_predictions_are_read_where_there_is_no_png(tmp_path):
    dataset_with_predictions(tmp_path)
    expected = run_evaluate(tmp_path)
    for png in sorted((tmp_path / "pred").glob("*.png")):
        io.write_disparity(png.with_suffix(".pfm"), io.read_disparity(png))
        png.unlink()
    assert run_evaluate(tmp_path) == expected


def test_missing_or_misshapen_prediction_is_named(tmp_path):
    dataset_with_predictions(tmp_path)
    (tmp_path / "pred" / "f1.png").unlink()
    with pytest.raises(DataError, match=r"pred/f1.png: no prediction for frame 'f1'"):
        run_evaluate(tmp_path)
    io.write_disparity(tmp_path / "pred" / "f1.png", np.ones((H, W + 1), np.float32))
    with pytest.raises(DataError, match=r"f1.png: size 17x10 differs from the frame's 16x10"):
        run_evaluate(tmp_path)


def test_kitti_colour_map_and_error_image():
    d = np.array([[0.0, 1.0, 50.0, 100.0]])
    rgb = colorize_disparity(d, max_disp=100.0)
    assert rgb[0, 0].tolist() == list(INVALID)  # invalid: a grey no disparity takes
    scale = colorize_disparity(np.linspace(1e-3, 1.0, 20000)[None], 1.0)[0].astype(int)
    assert np.abs(scale - np.array(INVALID)).sum(1).min() > 30  # far from every colour of it
    assert rgb[0, 3].tolist() == [255, 255, 255]  # top of the scale: white
    assert rgb[0, 1, 2] > rgb[0, 1, 0]  # near zero: dark blue
    gt = np.array([[10.0, 10.0, 10.0, 0.0, 10.0]])
    err = error_image(np.array([[10.0, 30.0, 70.0, 5.0, 0.0]]), gt)
    assert err[0, 0].tolist() == [49, 54, 149]  # no error: the devkit's darkest blue
    assert err[0, 1].tolist() == [244, 109, 67]  # 20 px: min(20 / 3, 2 / 0.05) in [4, 8)
    assert err[0, 2].tolist() == [165, 0, 38]  # 60 px: 20 >= 16, the darkest red
    assert err[0, 3].tolist() == [0, 0, 0]  # no ground truth
    assert err[0, 4].tolist() == [0, 0, 0]  # no prediction


def test_comparison_sheet_lays_out_maps_and_errors():
    from revlight.viz import comparison_sheet

    h, w = 40, 120
    gt = np.tile(np.linspace(5.0, 40.0, w), (h, 1))
    holes = gt.copy()
    holes[:, w // 2:] = 0
    wrong = gt + 10.0
    image = np.full((h, w, 3), 0.5, np.float32)
    sheet = comparison_sheet(image, gt, gt, {"exact": gt, "holes": holes, "wrong": wrong})
    assert sheet.shape == (4 * h + 42 + 28, 2 * w, 3) and sheet.dtype == np.uint8  # + legends
    corner = (slice(h - 10, h), slice(w - 30, w))  # clear of the labels
    exact_err = sheet[h:2 * h, w:][corner]
    assert (exact_err == (49, 54, 149)).all()  # the devkit's smallest error colour
    holes_map = sheet[2 * h:3 * h, :w][corner]
    assert (holes_map == INVALID).all()  # no value: grey
    wrong_err = sheet[3 * h:, w:][corner]
    assert (wrong_err[..., 0] > wrong_err[..., 2]).all()  # red: above the D1 threshold
    np.testing.assert_array_equal(sheet[h:2 * h, :w][corner], colorize_disparity(gt, 40.0)[corner])
    with pytest.raises(ValueError, match="holes"):
        comparison_sheet(image, gt, gt, {"holes": holes[:, :10]})


def test_frame_sheet_panels_on_a_fixed_scale():
    from revlight.viz import colour_bar, error_legend, frame_sheet

    h, w = 40, 160
    gt = np.tile(np.linspace(5.0, 40.0, w), (h, 1))
    pred = gt.copy()
    pred[:, w // 2:] += 10.0  # the right half wrong
    image = np.full((h, w, 3), 0.5, np.float32)
    sheet = frame_sheet(image, pred, 64.0, gt, gt)
    assert sheet.shape == (4 * h + 42 + 28, w, 3) and sheet.dtype == np.uint8
    below = slice(h - 12, h)  # rows clear of the labels
    panel = lambda i: sheet[i * h:(i + 1) * h][below]  # noqa: E731
    np.testing.assert_array_equal(panel(1), colorize_disparity(gt, 64.0)[below])  # ground truth
    np.testing.assert_array_equal(panel(2), colorize_disparity(pred, 64.0)[below])  # prediction
    np.testing.assert_array_equal(panel(3), error_image(pred, gt, gt)[below])  # error
    assert (panel(3)[:, : w // 2] == (49, 54, 149)).all()  # the exact half: the smallest error
    np.testing.assert_array_equal(sheet[4 * h:4 * h + 42], error_legend(w))
    np.testing.assert_array_equal(sheet[-28:], colour_bar(w, 64.0, "px"))
    # the scale is fixed: a frame with other values colours 20 px as this one does
    other = frame_sheet(image, np.full((h, w), 20.0), 64.0)
    assert other.shape == (2 * h + 28, w, 3)  # no ground truth: no ground truth, error, legend
    assert (other[h:2 * h][below] == colorize_disparity(np.full((1, 1), 20.0), 64.0)[0, 0]).all()
    bar = colour_bar(w, 64.0, "px")[:12]
    np.testing.assert_array_equal(bar[0, -1], colorize_disparity(np.full((1, 1), 64.0), 64.0)[0, 0])


def test_variance_sheet_marks_gamma():
    from revlight.viz import variance_sheet

    h, w = 30, 120
    consensus = np.full((h, w), 10.0)
    variance = np.tile(np.linspace(0, 12.0, w), (h, 1))
    sheet = variance_sheet(np.zeros((h, w, 3)), consensus, variance, 64.0, gamma=3.0)
    assert sheet.shape == (3 * h + 2 * 28, w, 3)
    bar = sheet[-28:-16]  # the variance's bar, 0 .. 4 gamma = 12 px^2
    x = int(round(3.0 / 12.0 * (w - 1)))
    assert (bar[:, x] == 0).all()  # gamma marked in black
    np.testing.assert_array_equal(sheet[2 * h + 28:3 * h + 28][-5:, -40:],
                                  colorize_disparity(np.clip(variance, 1e-6, None), 12.0)[-5:, -40:])


def test_the_depth_metrics_baseline_is_the_evaluations_where_it_sets_one(tmp_path):
    # the authors' KITTI code assumes 0.54 m (data.depth_baseline); depths scale with it
    dataset_with_predictions(tmp_path, lambda i, p: p + 1.0)
    calibrated = run_evaluate(tmp_path)["all"]  # the folder's baseline, 0.5 m
    doubled = run_evaluate(tmp_path, ["task.baseline=1.0"])["all"]
    assert doubled["rmse"] == pytest.approx(2 * calibrated["rmse"], rel=1e-5)
    assert doubled["abs_rel"] == pytest.approx(calibrated["abs_rel"], rel=1e-5)
    assert doubled["d1"] == calibrated["d1"]  # disparities are what they are
    kitti = revlight.compose(["task=evaluate", "data=kitti2015"])
    assert kitti.task.baseline == 0.54 and revlight.compose(["task=evaluate"]).task.baseline is None


def test_ground_truth_without_a_valid_pixel_stops_with_one_line(tmp_path):
    dataset_with_predictions(tmp_path)
    for path in (tmp_path / "gt").glob("*.png"):
        io.write_disparity(path, np.zeros((H, W), np.float32))
    with pytest.raises(DataError, match=r"has a valid ground-truth pixel: nothing to score"):
        run_evaluate(tmp_path)
    assert not (tmp_path / "out" / "metrics.json").exists()
