"""revlight.testing: the kit's data is right, every built-in passes its checks, and a broken
component of each kind fails its check with a message naming the problem."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest
import torch
import torch.nn.functional as F
from torch import nn

import revlight
from revlight import testing
from revlight.testing import (
    FILTER_MIN_GAIN,
    MATCHER_MIN_ACCURACY,
    MATCHER_MIN_DENSITY,
    check_backbone,
    check_completion,
    check_dataset,
    check_filter,
    check_matcher,
    make_stereo_pair,
    stereo_pair,  # noqa: F401 - the kit's fixture
    synth_root,  # noqa: F401 - the kit's fixture
)

#: Small sizes the built-in backbones accept (as in tests/backbones/test_backbones.py).
BACKBONE_SIZE = {"stereodepth": (64, 64), "psmnet": (32, 64), "gwcnet": (32, 64),
                 "iresnet": (64, 64)}


# -- the kit's data ---------------------------------------------------------------------------
def test_the_pair_and_its_ground_truth(stereo_pair):  # noqa: F811
    pair = stereo_pair
    assert pair.shape == (2, 3, 64, 128) and len(pair) == 2
    assert pair.left.dtype == torch.float32 and 0 <= pair.left.min() and pair.left.max() <= 1
    for truth, mask in ((pair.disparity, pair.noc), (pair.disparity_right, pair.noc_right)):
        assert truth.shape == mask.shape == (2, 1, 64, 128)
        assert truth.dtype == torch.float32 and mask.dtype == torch.bool
        assert truth.min() > 0 and truth.max() < pair.max_disp == testing.DEFAULT_MAX_DISP
        assert 0.85 < mask.float().mean() < 0.99
    # The truth is exact: the right image sampled at x - d is the left image where both see it.
    height, width = 64, 128
    x = torch.arange(width).view(1, 1, width).expand(2, height, width) - pair.disparity[:, 0]
    y = torch.arange(height).view(1, height, 1).expand(2, height, width)
    grid = torch.stack([2 * x / (width - 1) - 1, 2 * y / (height - 1) - 1], -1)
    warped = F.grid_sample(pair.right, grid, align_corners=True)
    error = (warped - pair.left).abs().mean(1, keepdim=True)
    assert error[pair.noc].median() < 0.02
    assert error[pair.noc].median() < 0.2 * error[~pair.noc].median()
    # new tensors every time, the same values
    again = make_stereo_pair()
    assert again.left is not pair.left and torch.equal(again.left, pair.left)
    one = pair.select(1)
    assert one.shape == (1, 3, 64, 128) and one.seeds == (1,)
    assert torch.equal(one.disparity, make_stereo_pair(seeds=(1,)).disparity)


def test_the_dataset_fixture_is_read_by_the_readers(synth_root):  # noqa: F811
    report = check_dataset("synth", root=synth_root, split="training", n_train=2, n_test=1,
                           height=64, width=128)
    assert report["len"] == 2 and report["size"] == (64, 128)
    assert {"left", "right", "gt", "gt_noc", "obj", "lidar", "meta"} == set(report["keys"])
    assert check_dataset("synth", root=synth_root, split="testing", n_train=2, n_test=1,
                         height=64, width=128, generate=False)["len"] == 1
    assert check_dataset("kitti2015", root=synth_root, split="training")["len"] == 2
    folder = check_dataset("folder", root=synth_root, split="training", left="image_2",
                           right="image_3", gt="disp_occ_0", gt_noc="disp_noc_0")
    assert set(folder["keys"]) == {"left", "right", "gt", "gt_noc", "meta"}


def _python(code: str) -> None:
    """Run ``code`` in a fresh interpreter; it must succeed."""
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr


def test_importing_revlight_imports_neither_the_kit_nor_pytest():
    _python("import sys, revlight; revlight.available('matcher'); "
            "assert 'pytest' not in sys.modules, 'pytest'; "
            "assert 'revlight.testing' not in sys.modules, 'revlight.testing'")


def test_the_kit_imports_without_pytest_and_exports_its_fixtures_with_it():
    _python("import sys; sys.modules['pytest'] = None; import revlight.testing as t; "
            "assert not hasattr(t, 'stereo_pair') and 'stereo_pair' not in t.__all__; "
            "t.check_matcher('bm')")
    namespace: dict = {}
    exec("from revlight.testing import *", namespace)
    assert {"check_matcher", "stereo_pair", "synth_root", "isolated_registries"} <= set(namespace)


def test_restored_registries_undoes_registrations(tmp_path, monkeypatch):
    (tmp_path / "kitprobe_module.py").write_text("VALUE = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with testing.restored_registries(forget_modules=("kitprobe_",)) as registries:
        revlight.register("matcher", "kit_probe", "revlight.matching.bm:BlockMatcher")
        assert "kit_probe" in registries["matcher"].available()
        importlib.import_module("kitprobe_module")  # imported inside, forgotten on exit
    assert "kit_probe" not in revlight.available("matcher")
    assert "kitprobe_module" not in sys.modules


# -- the built-ins pass -----------------------------------------------------------------------
@pytest.mark.parametrize("name", ["bm", "sgm"])
def test_builtin_matchers_pass(name):
    report = check_matcher(name)
    for view in ("", "_right"):
        assert report[f"accuracy{view}"] > MATCHER_MIN_ACCURACY + 0.2, report
        assert report[f"density{view}"] > MATCHER_MIN_DENSITY + 0.3, report


def test_a_built_matcher_passes_with_its_own_max_disp():
    matcher = revlight.build("matcher", "bm", max_disp=40, edges="valid")
    assert check_matcher(matcher)["accuracy"] > 0.7
    with pytest.raises(ValueError, match="max_disp <= 64"):
        check_matcher("bm", max_disp=192)
    with pytest.raises(TypeError, match="for building by name"):
        check_matcher(matcher, block=3)


@pytest.mark.parametrize("name, min_gain", [("none", 0.0), ("lrc", FILTER_MIN_GAIN),
                                            ("wild", FILTER_MIN_GAIN)])
def test_builtin_filters_pass(name, min_gain):
    report = check_filter(name, min_gain=min_gain)
    assert report["kept_accuracy"] >= report["accuracy"] + min_gain
    if name == "none":
        assert report["kept"] == 1.0


def test_lrc_passes_on_another_matcher():
    check_filter("lrc", matcher="sgm", min_gain=0.0)


@pytest.mark.parametrize("name", sorted(BACKBONE_SIZE))
def test_builtin_backbones_pass(name):
    report = check_backbone(name, max_disp=16, size=BACKBONE_SIZE[name])
    assert report["size"] == BACKBONE_SIZE[name]


def test_builtin_completion_passes():
    assert check_completion("monoresmatch", width=0.25, batch=1)["outputs"] == 7


# -- broken matchers fail ---------------------------------------------------------------------
def sad(left, right, max_disp, sign=1):
    if sign < 0:  # left x against right x + d: the wrong direction
        left, right = left.flip(3), right.flip(3)
    cost = revlight.build_cost_volume(left, right, max_disp, lambda a, b: (a - b).abs().mean(1))
    cost = F.avg_pool2d(cost, 5, stride=1, padding=2, count_include_pad=False)
    return cost.flip(3) if sign < 0 else cost


class SAD(revlight.Matcher):
    def cost_volume(self, left, right):
        return sad(left, right, self.max_disp)


class Backwards(revlight.Matcher):
    def cost_volume(self, left, right):
        return sad(left, right, self.max_disp, sign=-1)


class HighestIsBest(revlight.Matcher):
    def cost_volume(self, left, right):
        return -sad(left, right, self.max_disp).nan_to_num(posinf=1e3)


class OneCandidateShort(revlight.Matcher):
    def cost_volume(self, left, right):
        return sad(left, right, self.max_disp)[:, 1:]


class Overriding(SAD):
    """Overrides __call__ around the shared WTA; ``broken`` picks what it gets wrong."""

    def __init__(self, max_disp=24, broken=""):
        super().__init__(max_disp)
        self.broken = broken

    def __call__(self, left, right):
        if self.broken != "no_size_check":
            revlight.check_pair(left, right)
        else:
            right = F.pad(right, (0, left.shape[-1] - right.shape[-1]))
        matching = revlight.winner_take_all(self.cost_volume(left, right))
        d, dr, cost = matching.disparity, matching.disparity_right, matching.cost
        if self.broken == "float64":
            d = d.double()
        elif self.broken == "no_batch":
            d = d[0]
        elif self.broken == "too_far":
            d = d + self.max_disp
        elif self.broken == "nan":
            d = d.masked_fill(d > 10, float("nan"))
        elif self.broken == "no_right":
            dr = None
        elif self.broken == "swapped_frames":
            d, dr = d.flip(0), dr.flip(0)
        elif self.broken == "other_cost":
            cost = cost * 2
        elif self.broken == "no_cost":
            cost = None
        elif self.broken == "in_place":
            left.mul_(0.5)
        elif self.broken == "tuple":
            return d, dr
        elif self.broken == "meta_device":
            d = d.to("meta")
        return revlight.Matching(d, dr, cost)


class NoVolume(revlight.Matcher):
    """A matcher without a volume that forgets to override __call__."""


@pytest.mark.parametrize("matcher, message", [
    (Backwards(24), "valid disparities are within 1 px of the truth"),
    (HighestIsBest(24), "lower cost = better"),
    (OneCandidateShort(24), r"cost_volume must return B x \(max_disp\+1\) x H x W"),
    (NoVolume(24), "implements neither cost_volume"),
    (Overriding(24, "float64"), "Matching.disparity must be a 2 x 1 x 64 x 128 float32 tensor,"
                                " got 2 x 1 x 64 x 128 float64"),
    (Overriding(24, "no_batch"), "Matching.disparity must be a 2 x 1 x 64 x 128"),
    (Overriding(24, "too_far"), r"spans \[24, 48\], outside \[0, max_disp = 24\]"),
    (Overriding(24, "nan"), "NaN or infinite values"),
    (Overriding(24, "no_right"), "disparity_right is None"),
    (Overriding(24, "swapped_frames"), "frames of a batch must be matched independently"),
    (Overriding(24, "other_cost"), "Matching.cost differs from cost_volume"),
    (Overriding(24, "in_place"), "changed its input images in place"),
    (Overriding(24, "no_size_check"), "a pair of different sizes must raise ValueError"),
    (Overriding(24, "tuple"), "must return a revlight.Matching, got tuple"),
    (Overriding(24, "meta_device"), "is on meta, its inputs on cpu"),
    (lambda left, right: None, "not a revlight.Matcher"),
])
def test_broken_matchers_fail(matcher, message):
    with pytest.raises(AssertionError, match=message):
        check_matcher(matcher)


def test_a_matcher_without_a_volume_and_without_a_right_view():
    assert check_matcher(Overriding(24))["accuracy"] > 0.7  # not broken, it passes
    report = check_matcher(Overriding(24, "no_cost"))  # cost=None from an own __call__: fine
    assert report["accuracy"] > 0.7
    assert "accuracy_right" not in check_matcher(Overriding(24, "no_right"), right_view=False)


def test_the_sad_matcher_of_docs_plugins_passes():
    report = check_matcher(SAD(24))
    assert min(report["accuracy"], report["accuracy_right"]) > 0.75


# -- broken filters fail ----------------------------------------------------------------------
class Broken:
    """A filter around lrc that gets one thing wrong."""

    def __init__(self, broken):
        self.broken = broken
        self.lrc = revlight.build("filter", "lrc")

    def __call__(self, matching, left, right, matcher=None):
        mask = self.lrc(matching, left, right, matcher)
        if self.broken == "needs_cost":
            return mask & (matching.cost.min(1, keepdim=True).values >= 0)
        if self.broken == "float":
            return mask.float()
        if self.broken == "no_channel":
            return mask[:, 0]
        if self.broken == "inverted":
            return ~mask
        if self.broken == "nothing":
            return torch.zeros_like(mask)
        if self.broken == "in_place":
            matching.disparity[~mask] = 0
        return mask


@pytest.mark.parametrize("broken, message", [
    ("float", "the mask must be a 2 x 1 x 64 x 128 bool tensor, got 2 x 1 x 64 x 128 float32"),
    ("no_channel", "the mask must be a 2 x 1 x 64 x 128 bool tensor, got 2 x 64 x 128 bool"),
    ("inverted", "must keep the trustworthy pixels"),
    ("nothing", "a filter must keep some"),
    ("in_place", "changed Matching.disparity"),
    ("needs_cost", "raised AttributeError .* raises ValueError saying so"),
])
def test_broken_filters_fail(broken, message):
    with pytest.raises(AssertionError, match=message):
        check_filter(Broken(broken))


def test_a_random_mask_selects_nothing():
    def coin(matching, left, right, matcher=None):
        return torch.rand(matching.disparity.shape, generator=torch.Generator().manual_seed(0)) < .5

    with pytest.raises(AssertionError, match="must keep the trustworthy pixels"):
        check_filter(coin)
    check_filter(coin, min_gain=-0.02)  # not worse than all pixels, within noise


# -- broken backbones fail --------------------------------------------------------------------
class Tiny(nn.Module):
    """The small correlation network of docs/backbones.md, with switches that break it."""

    multiple = 4

    def __init__(self, max_disp=16, broken=""):
        super().__init__()
        self.max_disp, self.broken = max_disp, broken
        self.loss_weights = (1.0,) if broken == "one_weight" else (0.5, 1.0)
        self.features = nn.Sequential(nn.Conv2d(3, 8, 3, 2, 1), nn.ReLU(), nn.Conv2d(8, 8, 3, 2, 1))
        self.refine = nn.Conv2d(4, 1, 3, padding=1)
        if broken == "unused":
            self.head = nn.Conv2d(8, 1, 1)

    def forward(self, left, right):
        from revlight.backbones.common import (disparity_regression,
                                               groupwise_correlation_volume, upsample_disparity)

        height, width = left.shape[-2:]
        if height % self.multiple or width % self.multiple:
            raise ValueError(f"tiny needs multiples of {self.multiple}")
        volume = groupwise_correlation_volume(self.features(left), self.features(right),
                                              self.max_disp // 4, num_groups=1)
        quarter = disparity_regression(volume[:, 0]) * 4
        coarse = upsample_disparity(quarter, height, width)
        fine = torch.relu(coarse + self.refine(torch.cat([coarse, left], 1)))
        if self.broken == "quarter":
            return [quarter, fine] if self.training else [quarter]
        if self.broken == "all_in_eval":
            return [coarse, fine]
        if self.broken == "detached":
            fine = fine.detach()
        if self.broken == "tensor":
            return fine
        return [coarse, fine] if self.training else [fine]


class NoMultiple(Tiny):
    multiple = None


def test_a_working_small_backbone_passes():
    assert check_backbone(Tiny()) == {"outputs": 2, "size": (64, 64)}
    with pytest.raises(ValueError, match="not a multiple of 4"):
        check_backbone(Tiny(), size=(30, 64))


@pytest.mark.parametrize("net, message", [
    (Tiny(broken="quarter"), r"in training mode\[0\] \(of 2\) must be a 2 x 1 x 64 x 64"),
    (Tiny(broken="all_in_eval"), "returns 2 maps in eval mode; the contract is the finest alone"),
    (Tiny(broken="unused"), "no gradient reaches head.weight, head.bias"),
    (Tiny(broken="detached"), "no gradient reaches refine.weight"),
    (Tiny(broken="one_weight"), "returns 2 maps in training mode but has 1 loss_weights"),
    (Tiny(broken="tensor"), "must return a non-empty list of B x 1 x H x W .*, got Tensor"),
    (NoMultiple(), "needs a class attribute `multiple`"),
    (nn.Identity(), "needs a class attribute `multiple`"),
])
def test_broken_backbones_fail(net, message):
    with pytest.raises(AssertionError, match=message):
        check_backbone(net)
    assert net.training  # the mode it came in


def test_a_broken_completion_fails():
    class Flat(nn.Module):
        def __init__(self):
            super().__init__()
            self.scale = nn.Parameter(torch.ones(1))

        def forward(self, image, sparse):
            return sparse * self.scale  # a tensor, not a list

    with pytest.raises(AssertionError, match="must return a non-empty list"):
        check_completion(Flat())


# -- broken datasets fail ---------------------------------------------------------------------
class Samples(torch.utils.data.Dataset):
    """Samples of the kit's dataset, changed by ``edit(sample)``."""

    def __init__(self, root, edit=None, length=None):
        self.inner = revlight.build("dataset", "kitti2015", root=root, split="training")
        self.edit, self.length = edit, length

    def __len__(self):
        return len(self.inner) if self.length is None else self.length

    def __getitem__(self, index):
        sample = self.inner[index]
        if self.edit is not None:
            self.edit(sample)
        return sample


def _set(key, value):
    def edit(sample):
        sample[key] = value(sample)
    return edit


def _drop_meta(sample):
    del sample["meta"]["focal"]


@pytest.mark.parametrize("edit, message", [
    (_set("gt_noc", lambda s: torch.where(s["gt_noc"] > 0, s["gt_noc"], -1.0)),
     "'gt_noc' has negative values .* invalid pixels are 0"),
    (_set("lidar", lambda s: s["lidar"].masked_fill(s["lidar"] == 0, float("nan"))),
     "'lidar' has NaN or infinite values"),
    (_set("left", lambda s: s["left"] * 255), r"'left' must hold finite values in \[0, 1\]"),
    (_set("right", lambda s: s["right"][:, :, :-8]), "'right' must be 3 x 64 x 128"),
    (_set("gt", lambda s: s["gt"].double()), "'gt' must be torch.float32"),
    (_set("gt", lambda s: torch.where(s["gt_noc"] > 0, 0.0, s["gt"])),
     "'gt_noc' is valid at .* pixels where 'gt' is not"),
    (_drop_meta, "meta lacks focal"),
    (_set("meta", lambda s: {**s["meta"], "id": 7}), "meta\\['id'\\] must be a non-empty string"),
    (_set("meta", lambda s: {**s["meta"], "id": "same"}), "share ids"),
])
def test_broken_datasets_fail(synth_root, edit, message):  # noqa: F811
    check_dataset(Samples(synth_root))  # unchanged, it passes
    with pytest.raises(AssertionError, match=message):
        check_dataset(Samples(synth_root, edit))


def test_an_empty_dataset_fails(synth_root):  # noqa: F811
    with pytest.raises(AssertionError, match="len\\(dataset\\) is 0"):
        check_dataset(Samples(synth_root, length=0))
    with pytest.raises(AssertionError, match="not a torch.utils.data.Dataset"):
        check_dataset([{"left": torch.zeros(3, 4, 4)}])
