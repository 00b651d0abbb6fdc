"""A disparity map stored at another scale than x256 is found from its frame's images: ground
truth and LiDAR stop the task naming the file and the likely scale, proxies and predictions
are warned of, task=check_data lists every such file."""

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
from revlight.data.io import DataError
from revlight.data.scale import stored_scale
from revlight.data.synth import render_frame


SIZE = ["data.n_train=2", "data.n_test=2"]


def stored(disparity: np.ndarray, scale: float) -> np.ndarray:
    """What a map written round(d * scale) reads as under the x256 convention."""
    return np.round(disparity * scale) / io.PNG16_SCALE


@pytest.mark.parametrize("textures", ["mixed", "rich"])
def test_the_true_scale_is_never_flagged_and_a_wrong_one_is_named(textures):
    flagged = {128: 0, 16: 0, 512: 0}
    for seed in range(8):
        frame = render_frame(seed, 128, 384, textures=textures)
        left, right, disp = frame["left"], frame["right"], frame["disp_occ"]
        assert stored_scale(left, right, stored(disp, 256)) is None
        assert stored_scale(left, right, stored(frame["lidar"], 256)) is None
        for scale in flagged:
            found = stored_scale(left, right, stored(disp, scale))
            if found is not None:
                flagged[scale] += 1
                assert found[0] == 256 / scale and found[2] < 0.8 * found[1]
    # every map of the true scale passes; a wrong one is caught on most frames with clear
    # texture (mixed), on fewer where repeated texture blurs it (rich): a task stops at the first
    assert all(n >= (6 if textures == "mixed" else 3) for n in flagged.values()), flagged


def test_too_few_pixels_give_no_verdict():
    frame = render_frame(0, 64, 128)
    sparse = np.zeros_like(frame["disp_occ"])
    sparse[::16, ::16] = frame["disp_occ"][::16, ::16] * 2  # 32 pixels
    assert stored_scale(frame["left"], frame["right"], sparse) is None


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    folder = tmp_path_factory.mktemp("scale")
    run(revlight.compose(["task=synth", f"data.root={folder / 'data'}", *SIZE,
                          f"output_dir={folder / 'synth'}"]))
    return folder / "data"


def rewrite(folder, scale: float) -> None:
    """Every map of ``folder`` rewritten as round(d * scale)."""
    for path in folder.glob("*.png"):
        values = io.read_disparity(path)
        cv2.imwrite(str(path), np.clip(np.round(values * scale), 0, 65535).astype(np.uint16))


def scored(root, out, *extra):
    return run(revlight.compose(["task=evaluate", f"data.root={root}", "data.split=testing", *SIZE,
                                 f"output_dir={out}", *extra]))


@pytest.mark.parametrize("scale", [16, 128, 512])
def test_ground_truth_of_another_scale_stops_the_task_naming_the_file(root, tmp_path, scale):
    import shutil

    copy = tmp_path / "data"
    shutil.copytree(root, copy)
    predictions = copy / "testing" / "disp_occ_0"
    shutil.copytree(predictions, tmp_path / "pred")  # right predictions: the true maps
    rewrite(copy / "testing" / "disp_occ_0", scale)
    with pytest.raises(DataError, match=rf"testing/disp_occ_0/0000\d\d_10.png: ground truth: the "
                                        rf"images match this map far better with its values "
                                        rf"x{256 / scale:g} .* stored x{scale} instead of x256"):
        scored(copy, tmp_path / "out", f"predictions={tmp_path / 'pred'}")
    result = subprocess.run([sys.executable, "-m", "revlight", "task=check_data",
                             f"data.root={copy}", "data.split=testing", *SIZE,
                             f"output_dir={tmp_path / 'check'}",
                             f"hydra.run.dir={tmp_path / 'run'}"],
                            capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert result.returncode == 1
    report = json.loads((tmp_path / "check" / "check_data.json").read_text())
    named = {p["file"] for p in report["problems"] if "disp_occ_0" in p["file"]}
    assert named  # the frames whose texture decides it; the scale each names is right
    for problem in report["problems"]:
        if "images match" in problem["problem"]:
            assert f"stored x{scale} instead of x256" in problem["problem"]


def test_proxies_and_predictions_of_another_scale_are_warned_of(root, tmp_path, caplog):
    import shutil

    proxies = tmp_path / "proxies"
    shutil.copytree(root / "testing" / "disp_occ_0", proxies)
    rewrite(proxies, 512)
    with caplog.at_level("WARNING", logger="revlight"):
        result = scored(root, tmp_path / "out", f"predictions={proxies}")
    lines = [r.getMessage() for r in caplog.records if "images match" in r.getMessage()]
    assert len(lines) == 1 and "stored x512 instead of x256, or the method that made it is " \
        "that far off" in lines[0], lines
    assert "the prediction is scored as it is" in lines[0]
    assert result["all"]["epe"] > 1  # scored as it is
    from revlight.data.module import dataset_from_config

    caplog.clear()
    data = revlight.compose([f"data.root={root}", "data.split=testing", *SIZE]).data
    dataset = dataset_from_config(data, proxies=str(proxies))
    with caplog.at_level("WARNING", logger="revlight"):
        for i in range(len(dataset)):
            dataset[i]
    lines = [r.getMessage() for r in caplog.records if "images match" in r.getMessage()]
    assert len(lines) == 1 and "(proxies; the other files of" in lines[0], lines
