"""The Python inference API: revlight.predict, load_backbone by name, hubconf, arrays in
matchers and filters."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

import revlight
from revlight.backbones import known
from revlight.backbones.module import predict_pair
from revlight.data.io import DataError

REPO = Path(__file__).resolve().parents[1]


def _shifted_pair(height: int = 40, width: int = 72, shift: int = 5, seed: int = 0):
    """A textured uint8 pair whose every pixel has disparity ``shift``."""
    rng = np.random.default_rng(seed)
    wide = (rng.random((height, width + shift, 3)) * 255).astype(np.uint8)
    return np.ascontiguousarray(wide[:, :width]), np.ascontiguousarray(wide[:, shift:])


def _tensor(array: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(array.astype(np.float32) / 255.0).permute(2, 0, 1)[None]


@pytest.mark.parametrize("name", ["bm", "sgm"])
def test_matchers_take_arrays_and_paths_as_tensors(name, tmp_path):
    left, right = _shifted_pair()
    matcher = revlight.build("matcher", name, max_disp=16)
    expected = matcher(_tensor(left), _tensor(right)).disparity
    interior = expected[0, 0, 4:-4, 20:-4]
    assert ((interior - 5).abs() < 0.5).float().mean() > 0.9  # the pair's disparity
    for got in (matcher(left, right).disparity,
                matcher(left.astype(np.float32) / 255, right.astype(np.float32) / 255).disparity,
                matcher(left.astype(np.uint16) * 257, right.astype(np.uint16) * 257).disparity):
        assert torch.equal(got, expected)
    paths = [tmp_path / "l.png", tmp_path / "r.png"]
    for path, image in zip(paths, (left, right)):
        cv2.imwrite(str(path), image[:, :, ::-1])  # RGB -> the file's BGR
    assert torch.equal(matcher(*paths).disparity, expected)
    assert torch.equal(matcher(str(paths[0]), str(paths[1])).disparity, expected)
    assert torch.equal(matcher.cost_volume(left, right), matcher.cost_volume(_tensor(left),
                                                                           _tensor(right)))


def test_plugin_matchers_and_filters_take_arrays():
    left, right = _shifted_pair()
    sgbm = revlight.build("matcher", "opencv_sgbm", max_disp=16)  # overrides __call__
    assert torch.equal(sgbm(left, right).disparity, sgbm(_tensor(left), _tensor(right)).disparity)
    bm = revlight.build("matcher", "bm", max_disp=16)
    matching = bm(left, right)
    for name in ("lrc", "wild", "none"):
        keep = revlight.build("filter", name)
        expected = keep(matching, _tensor(left), _tensor(right), bm)
        assert torch.equal(keep(matching, left, right, bm), expected)
        assert torch.equal(keep(matching, left=left, right=right, matcher=bm), expected)

    class Sad(revlight.Matcher):  # a new matcher: arrays in without a line for them
        def cost_volume(self, left, right):
            return revlight.build_cost_volume(left, right, self.max_disp,
                                              lambda a, b: (a - b).abs().sum(1))

    sad = Sad(max_disp=8)
    assert torch.equal(sad(left, right).disparity, sad(_tensor(left), _tensor(right)).disparity)


def test_a_filter_that_knows_only_tensors_takes_arrays_when_the_registry_builds_it(
        isolated_registries):
    class LeftHalf:  # a plugin's filter, written for tensors
        def __init__(self, share: float = 0.5) -> None:
            self.share = share

        def __call__(self, matching, left, right, matcher=None):
            assert isinstance(left, torch.Tensor) and isinstance(right, torch.Tensor)
            keep = matching.disparity > 0
            keep[..., int(keep.shape[-1] * self.share):] = False
            return keep

    revlight.register("filter", "left_half")(LeftHalf)
    left, right = _shifted_pair()
    bm = revlight.build("matcher", "bm", max_disp=16)
    matching = bm(left, right)
    built = revlight.build("filter", "left_half", share=0.25)
    assert isinstance(built, LeftHalf) and built.share == 0.25  # itself, its call decorated
    expected = LeftHalf(0.25)(matching, _tensor(left), _tensor(right), bm)
    assert torch.equal(built(matching, left, right, bm), expected)
    assert type(revlight.build("filter", "wild")).__name__ == "WILD"  # the built-ins as they are

    def everything(matching, left, right, matcher=None):  # a function, from a factory
        assert isinstance(left, torch.Tensor)
        return matching.disparity >= 0

    revlight.register("filter", "everything", lambda: everything)
    assert revlight.build("filter", "everything")(matching, left, right, bm).all()


def test_grey_and_batched_arrays_and_what_is_refused():
    left, right = _shifted_pair()
    grey = revlight.as_image(left[:, :, 0])
    assert grey.shape == (1, 1, 40, 72) and grey.dtype == torch.float32
    batch = revlight.as_image(np.stack([left, right]))
    assert batch.shape == (2, 3, 40, 72)
    assert torch.equal(batch[1], _tensor(right)[0])
    matcher = revlight.build("matcher", "bm", max_disp=16)
    with pytest.raises(ValueError, match=r"float with values in \[0, 254\]; float images must be "
                                         r"in \[0, 1\] \(pass uint8 as read, or divide by 255\)"):
        matcher(left.astype(np.float32), right.astype(np.float32))
    with pytest.raises(ValueError, match=r"right image array must be H x W x 3 .* got shape "
                                         r"\(40, 72, 2\)"):
        matcher(left, right[:, :, :2])
    with pytest.raises(TypeError, match="must be uint8, uint16 or float in"):
        matcher(left.astype(np.int32), right.astype(np.int32))
    with pytest.raises(TypeError, match="left image must be a torch.Tensor, a numpy array or a "
                                        "path, got list"):
        matcher(left.tolist(), right)
    with pytest.raises(ValueError, match="differ in shape"):
        matcher(left, right[:, :70])
    with pytest.raises(DataError, match="missing.png"):
        matcher("missing.png", right)


@pytest.fixture()
def released(tmp_path, monkeypatch):
    """An untrained Stereodepth saved in the authors' format as the released file would be."""
    monkeypatch.setenv("REVLIGHT_CHECKPOINTS", str(tmp_path / "ckpts"))
    torch.manual_seed(3)
    net = revlight.build("backbone", "stereodepth", max_disp=192).eval()
    path = tmp_path / "authors.tar"
    torch.save({"state_dict": {f"module.{k}": v for k, v in net.state_dict().items()}}, path)
    return net, path


def test_predict_pads_inside_and_returns_the_left_map(released, tmp_path):
    net, path = released
    left, right = _shifted_pair(45, 83)  # not multiples of the network's 64
    with torch.no_grad():
        expected = predict_pair(net, _tensor(left), _tensor(right))[0, 0].numpy()
    got = revlight.predict(left, right, model=path, backbone="stereodepth", device="cpu")
    assert got.shape == (45, 83) and got.dtype == np.float32
    np.testing.assert_allclose(got, expected, atol=1e-5)
    files = [tmp_path / "l.png", tmp_path / "r.png"]
    for file, image in zip(files, (left, right)):
        cv2.imwrite(str(file), image[:, :, ::-1])
    np.testing.assert_allclose(revlight.predict(*files, model=str(path), backbone="stereodepth"),
                               expected, atol=1e-5)
    np.testing.assert_allclose(revlight.predict(left, right, model=net), expected, atol=1e-5)
    batch = revlight.predict(np.stack([left, left]), np.stack([right, right]), model=net)
    assert batch.shape == (2, 45, 83)
    with pytest.raises(DataError, match="does not say which network it holds"):
        revlight.predict(left, right, model=path)
    with pytest.raises(ValueError, match="a network passed as model= is used as it is"):
        revlight.predict(left, right, model=net, max_disp=64)


def test_released_names_load_from_the_checkpoint_folder(released, monkeypatch, tmp_path):
    net, path = released
    folder = tmp_path / "ckpts"
    with pytest.raises(DataError, match=r"reversing_stereodepth_kitti.tar: the known checkpoint "
                                        r"'reversing_stereodepth_kitti' \(stereodepth\) is not "
                                        r"downloaded: get it from https://"):
        revlight.load_backbone("stereodepth_kitti")
    folder.mkdir()
    (folder / "stereodepth_kitti.tar").write_bytes(path.read_bytes())  # saved under the short name
    left, right = _shifted_pair(45, 83)
    with torch.no_grad():
        expected = predict_pair(net, _tensor(left), _tensor(right))[0, 0].numpy()
    for name in ("stereodepth_kitti", "reversing_stereodepth_kitti"):
        loaded = revlight.load_backbone(name)
        assert loaded.max_disp == 192 and not loaded.training
        with torch.no_grad():
            got = predict_pair(loaded, _tensor(left), _tensor(right))[0, 0].numpy()
        np.testing.assert_allclose(got, expected, atol=1e-5)
        np.testing.assert_allclose(revlight.predict(left, right, model=name), expected, atol=1e-5)
    digest = known.sha256_of(path)
    entry = known.KNOWN["reversing_stereodepth_kitti"]
    monkeypatch.setitem(known.KNOWN, "reversing_stereodepth_kitti",
                        dataclasses.replace(entry, sha256="0" * 64))
    with pytest.raises(DataError, match=f"sha256 {digest} is not the recorded 0000"):
        revlight.load_backbone("stereodepth_kitti")
    with pytest.raises(KeyError, match="no known checkpoint 'psmnet_middlebury'"):
        known.resolve("psmnet_middlebury")


def test_hubconf_entries_build_the_released_networks_from_local_files(released):
    net, path = released
    hub = torch.hub.load(str(REPO), "stereodepth_kitti", source="local", path=str(path),
                         trust_repo=True)
    assert not hub.training
    for key, value in net.state_dict().items():
        assert torch.equal(hub.state_dict()[key], value)
    import importlib.util

    spec = importlib.util.spec_from_file_location("hubconf", REPO / "hubconf.py")
    hubconf = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hubconf)
    entries = [name for name in dir(hubconf) if callable(getattr(hubconf, name))
               and not name.startswith("_")]
    assert {f"{name}_kitti" for name in ("psmnet", "gwcnet", "iresnet", "stereodepth")} <= set(entries)
    assert {f"raftstereo_{name}" for name in ("sceneflow", "middlebury", "eth3d", "realtime")} | {
        "iraftstereo_rvc"} <= set(entries)
    realtime = hubconf.raftstereo_realtime(pretrained=False)
    assert realtime.iters == 7 and realtime.shared_backbone and not realtime.training
    untrained = torch.hub.load(str(REPO), "iresnet_kitti", source="local", pretrained=False,
                               trust_repo=True)
    assert type(untrained).__name__ == "IResNet" and not untrained.training
    with pytest.raises(DataError, match="is not downloaded"):
        torch.hub.load(str(REPO), "psmnet_kitti", source="local", trust_repo=True)
