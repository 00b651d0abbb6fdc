"""The synthetic dataset: exact ground truth, occlusions, LiDAR, texture variety, files on disk."""

from __future__ import annotations

import functools
import json
import os

import cv2
import numpy as np
import pytest

from revlight.data import synth
from revlight.data.io import DataError, read_image, read_png16
from revlight.data.synth import (
    FRAME_FILES, default_focal, ensure_synth, frame_id, frame_seed, render_frame, synth_is_complete,
    write_synth,
)

H, W = 64, 192
SEEDS = (0, 1, 2)


@functools.lru_cache(maxsize=None)
def frame(seed: int, photometric: bool = False, height: int = H, width: int = W) -> dict:
    return render_frame(seed, height, width, photometric=photometric)


def warp_right(right: np.ndarray, disparity: np.ndarray) -> np.ndarray:
    """The right image sampled at x - d (linear in x): the left image where d is right."""
    height, width = disparity.shape
    x = np.arange(width)[None, :] - disparity
    x0 = np.floor(x).astype(int)
    a = (x - x0)[..., None]
    rows = np.arange(height)[:, None]
    return right[rows, np.clip(x0, 0, width - 1)] * (1 - a) + right[rows, np.clip(x0 + 1, 0, width - 1)] * a


def sample_row(values: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """values (H x W) at columns x (H x W, fractional): linear, floor and ceil neighbours."""
    height, width = values.shape
    x0 = np.floor(x).astype(int)
    a = x - x0
    rows = np.arange(height)[:, None]
    lo, hi = values[rows, np.clip(x0, 0, width - 1)], values[rows, np.clip(x0 + 1, 0, width - 1)]
    return lo * (1 - a) + hi * a, lo, hi


# ------------------------------------------------------------------ render_frame


def test_frame_contents():
    f = render_frame(5, H, W)
    assert f["left"].shape == f["right"].shape == (H, W, 3)
    for key in ("left", "right"):
        assert f[key].dtype == np.float32 and 0.0 <= f[key].min() and f[key].max() <= 1.0
    for key in ("disp_occ", "disp_noc", "disp_right", "lidar"):
        assert f[key].shape == (H, W) and f[key].dtype == np.float32
    assert f["obj_map"].dtype == np.uint8 and f["obj_map"].shape == (H, W)
    assert f["focal"] == pytest.approx(W * 721.5377 / 1242) and f["baseline"] == 0.54
    assert np.all(f["disp_occ"] > 0) and np.all(np.isfinite(f["disp_occ"]))
    noc = f["disp_noc"] > 0
    assert np.array_equal(f["disp_noc"][noc], f["disp_occ"][noc])
    assert 0 < f["horizon"] < H


def test_deterministic():
    a, b, c = render_frame(3, H, W), render_frame(3, H, W), render_frame(4, H, W)
    for key in ("left", "right", "disp_occ", "disp_noc", "obj_map", "lidar"):
        assert np.array_equal(a[key], b[key]), key
    assert not np.array_equal(a["left"], c["left"])
    assert not np.array_equal(a["disp_occ"], c["disp_occ"])


def test_photometric_switch_changes_only_the_images():
    clean, noisy = frame(0, False), frame(0, True)
    for key in ("disp_occ", "disp_noc", "obj_map", "lidar"):
        assert np.array_equal(clean[key], noisy[key]), key
    diff = np.abs(clean["left"] - noisy["left"])
    assert 0.005 < diff.mean() < 0.15


def test_rich_textures_keep_the_geometry_and_texture_every_surface():
    mixed, rich = render_frame(5, H, W), render_frame(5, H, W, textures="rich")
    for key in ("disp_occ", "disp_noc", "obj_map", "surface"):
        assert np.array_equal(mixed[key], rich[key]), key
    assert not np.array_equal(mixed["left"], rich["left"])
    scene = synth._sample_scene(np.random.default_rng(5), H, W, 100.0, 0.54)
    synth._retexture(scene, np.random.default_rng(6))
    specs = scene.wall["tex"] + [scene.ground["asphalt"]] + [p.tex for p in scene.objects]
    assert {s["kind"] for s in specs} == {"noise"}
    assert all(getattr(p, "band", None) is None for p in scene.objects)
    with pytest.raises(ValueError, match="textures"):
        render_frame(0, H, W, textures="smooth")


def test_bad_arguments():
    with pytest.raises(ValueError):
        render_frame(0, 0, W)
    with pytest.raises(ValueError):
        render_frame(0, H, W, focal=-1.0)


def test_warping_the_right_view_reproduces_the_left():
    """Exact ground truth: the right image at x - d matches the left on visible pixels, far
    better than with the disparity off by 2 px."""
    for seed in SEEDS:
        f = frame(seed)
        d, visible = f["disp_occ"], f["disp_noc"] > 0
        assert visible.mean() > 0.8
        error = lambda shift: np.abs(warp_right(f["right"], d + shift) - f["left"]).mean(-1)[visible].mean()  # noqa: E731
        exact = error(0.0)
        assert exact < 0.01
        assert exact < 0.25 * min(error(2.0), error(-2.0)), seed


def test_warping_holds_with_photometric_changes():
    """With gain, bias and noise the exact disparity still wins clearly once a global affine
    change between the views is allowed for (the noise bounds what is left)."""
    ratios = []
    for seed in SEEDS:
        f = frame(seed, True)
        d, visible = f["disp_occ"], f["disp_noc"] > 0
        left = f["left"][visible].ravel()
        errors = []
        for shift in (0.0, 2.0, -2.0):
            warped = warp_right(f["right"], d + shift)[visible].ravel()
            design = np.stack([warped, np.ones_like(warped)], 1)
            gain, bias = np.linalg.lstsq(design, left, rcond=None)[0]
            errors.append(np.abs(gain * warped + bias - left).mean())
        assert errors[0] < 0.03
        ratios.append(errors[0] / min(errors[1:]))
    assert max(ratios) < 0.75 and np.mean(ratios) < 0.5


def test_occluded_pixels_are_those_the_right_view_sees_nearer():
    matched, nearer = [], []
    for seed in SEEDS:
        f = frame(seed)
        d, noc, right = f["disp_occ"], f["disp_noc"], f["disp_right"]
        x_right = np.arange(W)[None, :] - d
        in_view = x_right >= 0
        assert np.all(noc[~in_view] == 0)
        occluded = in_view & (noc == 0)
        visible = noc > 0
        linear, lo, hi = sample_row(right, x_right)
        # visible: the right view sees the same point, so the same disparity, at x - d
        # (the right map sampled at pixel centres blurs it only next to its own depth edges)
        matched.append(np.abs(linear - d)[visible] < 0.25)
        # occluded: the right view sees something nearer there (where the occluder is
        # thinner than a pixel, e.g. a far pole, the pixel centres may miss it)
        nearer.append(np.maximum(lo, hi)[occluded] > d[occluded] + 0.25)
    assert np.concatenate(matched).mean() > 0.97
    assert np.concatenate(nearer).mean() > 0.95


def test_occlusions_lie_left_of_foreground():
    counts, nearer_right, object_right, hidden = [], [], [], []
    for seed in SEEDS:
        f = frame(seed)
        d, noc, obj = f["disp_occ"], f["disp_noc"], f["obj_map"]
        occluded = (np.arange(W)[None, :] - d >= 0) & (noc == 0)
        counts.append(occluded.sum())
        # the occluder appears to the right in the left view, and is an object unless the
        # occluded point is sky (which a building can hide)
        # (an occluder may lie beyond the left image's right border: skip the pixels where it could)
        reach = np.arange(W)[None, :] - d + f["disp_right"].max() < W
        for y, x in zip(*np.nonzero(occluded & reach)):
            nearer_right.append(np.any(d[y, x + 1:x + 65] > d[y, x] + 0.1))
            if f["surface"][y, x] != 0:
                object_right.append(np.any(obj[y, x + 1:x + 65] > 0))
        # the background pixel right next to an object's left edge is hidden from the right
        # camera when the object is wider than the disparity jump (a thin pole is not)
        edge = (obj[:, 1:] > 0) & (obj[:, :-1] == 0) & (d[:, 1:] > d[:, :-1] + 2.0)
        for y, x in zip(*np.nonzero(edge)):
            jump = d[y, x + 1] - d[y, x]
            run = obj[y, x + 1:x + 3 + int(np.ceil(jump))]
            if len(run) == 2 + int(np.ceil(jump)) and np.all(run == obj[y, x + 1]):
                hidden.append(noc[y, x] == 0)  # occluded, or out of the right view at the border
    assert min(counts) > 0 and np.mean(counts) > 0.005 * H * W
    assert np.mean(nearer_right) > 0.98
    assert np.mean(object_right) > 0.95
    assert len(hidden) > 10 and np.mean(hidden) > 0.95


def test_objects_depth_range_and_ground():
    for seed in SEEDS:
        f = frame(seed)
        labels = np.unique(f["obj_map"])
        assert len(labels[labels > 0]) >= 3
        d = f["disp_occ"]
        # scaled KITTI geometry: here (W = 192) the background is below 2 px, objects reach
        # at most ~28 px; the ground at the bottom row about 11 px
        assert d.min() > 0 and d.min() < 2.0 and d.max() < 32.0
        ground = f["surface"] == 1
        rows = np.flatnonzero(ground.all(axis=1) | (ground.sum(axis=1) > 10))
        by_row = np.array([d[r][ground[r]].mean() for r in rows])
        spread = np.array([np.ptp(d[r][ground[r]]) for r in rows])
        assert np.all(np.diff(by_row) > 0)  # disparity grows down the image
        assert spread.max() < 1e-3  # and is constant along a row (a level camera)
        assert rows.min() > f["horizon"]
        # the ground's disparity is linear in the row: d = baseline * (row - horizon) / height
        assert np.corrcoef(rows, by_row)[0, 1] > 0.9999
        # objects stand on the ground: where an object meets the ground below it, the two
        # disparities agree (so an object lower in the image is closer)
        obj = f["obj_map"]
        foot = (obj[:-1] > 0) & (f["surface"][1:] == 1)
        ys, xs = np.nonzero(foot)
        assert len(ys) > 0
        assert np.median(np.abs(d[ys, xs] - d[ys + 1, xs])) < 0.6


def test_default_size_disparity_range():
    """At 128 x 384 the nearest objects reach ~35-55 px, never 64."""
    maxima = [frame(seed, False, 128, 384)["disp_occ"].max() for seed in range(8)]
    assert max(maxima) < 60.0
    assert max(maxima) > 35.0


def test_lidar():
    densities, bleed, total, on_object = [], 0, 0, 0
    for seed in SEEDS:
        f = frame(seed)
        lidar, d = f["lidar"], f["disp_occ"]
        points = lidar > 0
        below = np.arange(H) > f["horizon"]
        densities.append(points[below].mean())
        assert (points & (f["surface"] == 0)).sum() <= 0.01 * points.sum()  # no returns from the sky
        error = lidar[points] - d[points]
        assert (np.abs(error) <= 1.0).mean() > 0.9
        far = points & (lidar < d - 1.0)  # the LiDAR saw past the surface the camera sees
        bleed += far.sum()
        on_object += (far & (f["obj_map"] > 0)).sum()
        total += points.sum()
        assert np.all(lidar[points] > 0) and lidar.max() < d.max() + 2.0
    assert 0.03 < min(densities) and max(densities) < 0.08
    assert bleed > 0 and on_object >= 0.7 * bleed  # bleed-through at foreground edges
    assert bleed < 0.05 * total


def test_lidar_density_is_resolution_independent():
    f = frame(0, False, 128, 384)
    below = np.arange(128) > f["horizon"]
    assert 0.03 < (f["lidar"] > 0)[below].mean() < 0.08


def test_texture_variety():
    stds, kinds = [], 0
    for seed in SEEDS:
        f = frame(seed)
        grey, obj = f["left"].mean(-1), f["obj_map"]
        for k in np.unique(obj[obj > 0]):
            inner = cv2.erode((obj == k).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
            if inner.sum() >= 20:
                stds.append(grey[inner].std())
    stds = np.array(stds)
    assert stds.min() < 0.01  # nearly uniform surfaces
    assert stds.max() > 0.08  # and richly textured ones
    assert ((stds > 0.01) & (stds < 0.08)).any()


# ------------------------------------------------------------------ write_synth


SMALL = dict(n_train=3, n_test=2, seed=7, height=32, width=96)


class Counter:
    """Counts (and can fail) calls to render_frame."""

    def __init__(self, fail_at: int | None = None) -> None:
        self.calls, self.fail_at = 0, fail_at

    def __call__(self, *args, **kwargs):
        self.calls += 1
        if self.fail_at is not None and self.calls == self.fail_at:
            raise KeyboardInterrupt("interrupted")
        return render_frame(*args, **kwargs)


def file_times(root) -> dict:
    return {p: p.stat().st_mtime_ns for p in root.rglob("*") if p.is_file()}


def test_write_synth_layout_and_contents(tmp_path):
    root = write_synth(tmp_path / "synth", progress=False, **SMALL)
    for split, count in (("training", 3), ("testing", 2)):
        for folder, suffix in FRAME_FILES.items():
            names = sorted(p.name for p in (root / split / folder).iterdir())
            assert names == [f"{frame_id(i)}{suffix}" for i in range(count)], (split, folder)
        for index in range(count):
            f = render_frame(frame_seed(7, split, index), 32, 96)
            sample = frame_id(index)
            assert np.abs(read_image(root / split / "image_2" / f"{sample}.png") - f["left"]).max() <= 0.5 / 255 + 1e-6
            assert np.abs(read_image(root / split / "image_3" / f"{sample}.png") - f["right"]).max() <= 0.5 / 255 + 1e-6
            for folder, key in (("disp_occ_0", "disp_occ"), ("disp_noc_0", "disp_noc"), ("lidar_0", "lidar")):
                stored = read_png16(root / split / folder / f"{sample}.png")
                assert np.array_equal(stored > 0, f[key] > 0), folder
                assert np.abs(stored - f[key]).max() <= 0.5 / 256 + 1e-6, folder
            obj = cv2.imread(str(root / split / "obj_map" / f"{sample}.png"), cv2.IMREAD_UNCHANGED)
            assert obj.dtype == np.uint8 and np.array_equal(obj, f["obj_map"])
            calib = dict(line.split(": ") for line in (root / split / "calib" / f"{sample}.txt").read_text().splitlines())
            assert float(calib["focal"]) == pytest.approx(default_focal(96)) and float(calib["baseline"]) == 0.54
    manifest = json.loads((root / "synth.json").read_text())
    assert manifest["params"] == {"n_train": 3, "n_test": 2, "seed": 7, "height": 32, "width": 96}
    assert manifest["counts"] == {"training": 3, "testing": 2}
    assert not (root / "synth.partial.json").exists()
    assert synth_is_complete(root, **SMALL)
    assert not synth_is_complete(root, **{**SMALL, "seed": 8})
    # the splits never share scenes
    a = read_image(root / "training" / "image_2" / "000000_10.png")
    b = read_image(root / "testing" / "image_2" / "000000_10.png")
    assert not np.array_equal(a, b)


def test_write_synth_rich_textures(tmp_path):
    """textures="rich": the rich renderings of the same scenes, a manifest that says so, and
    a root written with the other textures is stale for either."""
    rich = {**SMALL, "n_train": 1, "n_test": 0, "textures": "rich"}
    root = write_synth(tmp_path, progress=False, **rich)
    seed = frame_seed(7, "training", 0)
    stored = read_image(root / "training" / "image_2" / "000000_10.png")
    f = render_frame(seed, 32, 96, textures="rich")
    assert np.abs(stored - f["left"]).max() <= 0.5 / 255 + 1e-6
    assert np.abs(stored - render_frame(seed, 32, 96)["left"]).max() > 0.05
    gt = read_png16(root / "training" / "disp_occ_0" / "000000_10.png")
    assert np.abs(gt - f["disp_occ"]).max() <= 0.5 / 256 + 1e-6  # same geometry
    assert json.loads((root / "synth.json").read_text())["params"]["textures"] == "rich"
    assert synth_is_complete(root, **rich)
    assert not synth_is_complete(root, **{**rich, "textures": "mixed"})
    with pytest.raises(ValueError, match="textures"):
        write_synth(tmp_path / "other", progress=False, **{**rich, "textures": "plain"})


def test_write_synth_skips_a_complete_dataset_and_overwrites_on_request(tmp_path, monkeypatch):
    root = write_synth(tmp_path, progress=False, **SMALL)
    before = file_times(root)
    counter = Counter()
    monkeypatch.setattr(synth, "render_frame", counter)
    write_synth(root, progress=False, **SMALL)
    assert counter.calls == 0 and file_times(root) == before
    write_synth(root, progress=False, overwrite=True, **SMALL)
    assert counter.calls == 5 and synth_is_complete(root, **SMALL)


def test_write_synth_resumes_after_an_interruption(tmp_path, monkeypatch):
    monkeypatch.setattr(synth, "render_frame", Counter(fail_at=3))
    with pytest.raises(KeyboardInterrupt):
        write_synth(tmp_path, progress=False, **SMALL)
    assert not synth_is_complete(tmp_path, **SMALL) and (tmp_path / "synth.partial.json").exists()
    counter = Counter()
    monkeypatch.setattr(synth, "render_frame", counter)
    write_synth(tmp_path, progress=False, **SMALL)
    assert counter.calls == 3  # frames 0 and 1 of training were there
    assert synth_is_complete(tmp_path, **SMALL)
    # a frame with a file missing is rendered again
    (tmp_path / "testing" / "lidar_0" / "000001_10.png").unlink()
    (tmp_path / "synth.json").rename(tmp_path / "synth.partial.json")
    write_synth(tmp_path, progress=False, **SMALL)
    assert counter.calls == 4 and synth_is_complete(tmp_path, **SMALL)


def test_ensure_synth(tmp_path, monkeypatch):
    counter = Counter()
    monkeypatch.setattr(synth, "render_frame", counter)
    ensure_synth(tmp_path, progress=False, **SMALL)
    assert counter.calls == 5
    ensure_synth(tmp_path, progress=False, **SMALL)
    assert counter.calls == 5
    # other parameters: refused, naming them; task=synth (write_synth) renders them again,
    # and frames beyond the counts go
    smaller = {**SMALL, "n_train": 2, "seed": 9}
    with pytest.raises(DataError, match=r"holds the synthetic dataset with n_train=3, seed=7, not "
                                        r"the asked data.n_train=2 data.seed=9: a task does not "
                                        r"render it again; set another data.root"):
        ensure_synth(tmp_path, progress=False, **smaller)
    assert counter.calls == 5
    write_synth(tmp_path, progress=False, **smaller)
    assert counter.calls == 9 and synth_is_complete(tmp_path, **smaller)
    for folder, suffix in FRAME_FILES.items():
        assert not (tmp_path / "training" / folder / f"000002_10{suffix}").exists()
    f = render_frame(frame_seed(9, "training", 1), 32, 96)
    assert np.abs(read_image(tmp_path / "training" / "image_2" / "000001_10.png") - f["left"]).max() <= 0.5 / 255 + 1e-6


def test_write_synth_refuses_a_foreign_dataset(tmp_path):
    image = tmp_path / "training" / "image_2" / "000000_10.png"
    image.parent.mkdir(parents=True)
    image.write_bytes(b"not ours")
    with pytest.raises(DataError, match="not a dataset written by write_synth"):
        write_synth(tmp_path, progress=False, **SMALL)
    assert image.read_bytes() == b"not ours"


def test_write_synth_progress_and_argument_checks(tmp_path, capsys):
    write_synth(tmp_path, progress=True, **{**SMALL, "n_train": 1, "n_test": 1})
    assert "synth" in capsys.readouterr().err
    with pytest.raises(ValueError):
        write_synth(tmp_path / "x", n_train=-1, progress=False)
    with pytest.raises(TypeError):
        write_synth(tmp_path / "x", height=32.5, progress=False)


def test_progress_without_tqdm(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(__import__("sys").modules, "tqdm", None)  # import tqdm fails
    write_synth(tmp_path, progress=True, **{**SMALL, "n_train": 2, "n_test": 0})
    err = capsys.readouterr().err
    assert "synth 2/2 frames" in err and "ETA" in err


def test_frame_seeds_are_stable_and_distinct():
    assert frame_seed(0, "training", 0) == frame_seed(0, "training", 0)
    seeds = {frame_seed(s, split, i) for s in (0, 1) for split in ("training", "testing") for i in range(50)}
    assert len(seeds) == 200
    assert os.fspath(frame_id(12)) == "000012_10"
