"""The revlight-opencv plugin: StereoSGBM and StereoBM through the matcher contract.

The plugin's own tests: they use only revlight's public API and its test kit,
:mod:`revlight.testing`, as a third-party plugin's tests would.
"""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

import revlight
from revlight.testing import MATCHER_MIN_ACCURACY, check_matcher, stereo_pair  # noqa: F401

NAMES = ["opencv_sgbm", "opencv_bm"]


@pytest.mark.parametrize("name", NAMES)
def test_honours_the_matcher_contract(name):
    report = check_matcher(name)  # max_disp 24 on the kit's 2 x 3 x 64 x 128 scenes
    assert min(report["accuracy"], report["accuracy_right"]) > MATCHER_MIN_ACCURACY + 0.15


@pytest.mark.parametrize("name", NAMES)
def test_is_registered_by_the_plugin(name):
    entry = revlight.describe("matcher", name)
    assert entry.provider == "revlight-opencv" and entry.module == "revlight_opencv.matchers"


@pytest.mark.parametrize("name", NAMES)
def test_filters_use_its_views_or_say_what_they_lack(name, stereo_pair):
    matcher = revlight.build("matcher", name, max_disp=stereo_pair.max_disp)
    left, right = stereo_pair.left, stereo_pair.right
    matching = matcher(left, right)
    mask = revlight.build("filter", "lrc")(matching, left, right, matcher)  # both views
    assert mask.dtype == torch.bool and mask.shape == matching.disparity.shape
    assert 0.1 < mask[stereo_pair.noc].float().mean() < 1
    with pytest.raises(ValueError, match="needs a cost volume; OpenCV.* gives none"):
        revlight.build("filter", "wild")(matching, left, right, matcher)


def textured_pair(shift: int, height: int = 64, width: int = 160, seed: int = 0):
    """A smooth random texture (OpenCV's matchers like some blur) shifted by ``shift``."""
    g = torch.Generator().manual_seed(seed)
    texture = F.avg_pool2d(torch.rand(1, 3, height, width + shift, generator=g), 3, 1, 1)
    return texture[..., :width], texture[..., shift:shift + width]


@pytest.mark.parametrize("name", NAMES)
def test_both_views_recover_the_shift(name):
    shift, max_disp = 7, 32
    left, right = textured_pair(shift)
    matching = revlight.build("matcher", name, max_disp=max_disp)(left, right)
    assert matching.cost is None
    for disparity, region in ((matching.disparity, slice(60, 150)),
                              (matching.disparity_right, slice(10, 100))):
        assert disparity.shape == (1, 1, 64, 160) and disparity.dtype == torch.float32
        inner = disparity[0, 0, 10:-10, region]
        valid = inner > 0
        assert valid.float().mean() > 0.9, f"{name}: density {valid.float().mean():.2f}"
        assert ((inner[valid] - shift).abs() <= 0.5).float().mean() > 0.95


def test_values_above_max_disp_are_dropped():
    left, right = textured_pair(20)
    matching = revlight.build("matcher", "opencv_sgbm", max_disp=10)(left, right)
    assert matching.disparity.max() <= 10


def test_clear_errors():
    left, right = textured_pair(4, width=40)
    with pytest.raises(ValueError, match="wider than its 48 searched disparities, got width 40"):
        revlight.build("matcher", "opencv_sgbm", max_disp=40)(left, right)
    with pytest.raises(ValueError, match="odd"):
        revlight.build("matcher", "opencv_sgbm", block_size=4)
    with pytest.raises(ValueError, match="unknown SGBM mode 'fast'; known: sgbm, hh"):
        revlight.build("matcher", "opencv_sgbm", mode="fast")
    with pytest.raises(TypeError, match="accepted: max_disp, block_size"):
        revlight.build("matcher", "opencv_bm", window=5)
    with pytest.raises(NotImplementedError, match="exposes no cost volume"):
        revlight.build("matcher", "opencv_bm").cost_volume(left, right)
