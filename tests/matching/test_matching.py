"""The matcher contract: winner-take-all for both views, cost volumes, input checks."""

from __future__ import annotations

import math

import pytest
import torch

import revlight
from revlight.matching.base import build_cost_volume, winner_take_all

INF = math.inf
DEVICES = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])


def shifted_pair(shift: int, batch: int = 2, height: int = 12, width: int = 48, seed: int = 0):
    """A random texture and its view shifted by ``shift`` px: left x matches right x - shift."""
    g = torch.Generator().manual_seed(seed)
    texture = torch.rand(batch, 3, height, width + shift, generator=g)
    return texture[..., :width], texture[..., shift:shift + width]


class AbsDiff(revlight.Matcher):
    """A matcher that implements only cost_volume, as a plugin would."""

    def cost_volume(self, left, right):
        return build_cost_volume(left, right, self.max_disp, lambda l, r: (l - r).abs().mean(1))


def naive_right_disparity(cost):
    """Reference: right pixel x takes argmin over d of cost[d, y, x + d] (x + d < W)."""
    batch, ncand, height, width = cost.shape
    out = torch.zeros(batch, 1, height, width)
    for b in range(batch):
        for y in range(height):
            for x in range(width):
                costs = [cost[b, d, y, x + d].item() if x + d < width else INF
                         for d in range(ncand)]
                best = min(costs)
                out[b, 0, y, x] = costs.index(best) if best < INF else 0
    return out


def test_wta_hand_made_volume():
    # One row, four pixels, candidates 0..2; impossible candidates (x - d < 0) are inf.
    cost = torch.tensor([[
        [[5.0, 2.0, 9.0, 4.0]],
        [[INF, 1.0, 3.0, 4.0]],   # tie at x = 3 between d = 0 and d = 1: smaller d wins
        [[INF, INF, 0.5, 8.0]],
    ]])
    m = winner_take_all(cost)
    assert m.disparity.tolist() == [[[[0.0, 1.0, 2.0, 0.0]]]]
    # Right x reads cost[d, x + d]: x=0: [5, 1, 0.5] -> 2; x=1: [2, 3, 8] -> 0;
    # x=2: [9, 4, -] -> 1; x=3: [4, -, -] -> 0.
    assert m.disparity_right.tolist() == [[[[2.0, 0.0, 1.0, 0.0]]]]
    assert m.cost is cost
    assert m.disparity.dtype == torch.float32 and m.disparity.shape == (1, 1, 1, 4)


def test_wta_nan_counts_as_inf_and_no_candidate_gives_zero():
    cost = torch.tensor([[[[torch.nan, INF]], [[1.0, INF]]]])
    m = winner_take_all(cost)
    assert m.disparity.tolist() == [[[[1.0, 0.0]]]]


def test_wta_right_matches_reference_and_chunking():
    g = torch.Generator().manual_seed(1)
    cost = torch.rand(2, 6, 5, 11, generator=g)
    cost[:, 3:, :, 1] = INF
    full = winner_take_all(cost)
    chunked = winner_take_all(cost, chunk_elements=7)  # one row per chunk
    assert torch.equal(full.disparity, chunked.disparity)
    assert torch.equal(full.disparity_right, chunked.disparity_right)
    assert torch.equal(full.disparity_right, naive_right_disparity(cost))
    assert torch.equal(full.disparity, cost.argmin(1, keepdim=True).float())


def test_build_cost_volume_matches_loop_and_marks_impossible():
    left, right = shifted_pair(3, batch=1, height=4, width=10)
    max_disp = 5
    fn = lambda l, r: (l - r).abs().sum(1)  # noqa: E731
    cost = build_cost_volume(left, right, max_disp, fn)
    chunked = build_cost_volume(left, right, max_disp, fn, chunk_elements=1)
    assert cost.shape == (1, max_disp + 1, 4, 10)
    for d in range(max_disp + 1):
        for x in range(10):
            if x - d < 0:
                assert torch.isinf(cost[0, d, :, x]).all()
            else:
                expected = (left[0, :, :, x] - right[0, :, :, x - d]).abs().sum(0)
                torch.testing.assert_close(cost[0, d, :, x], expected)
    assert torch.equal(cost, chunked)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("shift", [0, 4, 7])
def test_cost_volume_matcher_recovers_shift_in_both_views(device, shift):
    left, right = shifted_pair(shift)
    m = AbsDiff(max_disp=10)(left.to(device), right.to(device))
    assert isinstance(m, revlight.Matching) and m.cost.shape == (2, 11, 12, 48)
    assert m.disparity.device.type == device
    # Left pixels with x >= shift see their match; right pixels all do (x + shift < W).
    assert (m.disparity[..., shift:] == shift).all()
    assert (m.disparity_right[..., : 48 - shift] == shift).all()


def test_occluded_left_border_fails_left_right_consistency():
    shift = 6
    left, right = shifted_pair(shift)
    m = AbsDiff(max_disp=10)(left, right)
    x = torch.arange(48).view(1, 1, 1, 48).expand_as(m.disparity)
    target = (x - m.disparity.long()).clamp(min=0)
    d_right = m.disparity_right.gather(3, target)
    consistent = (m.disparity - d_right).abs() <= 1
    # Every visible pixel is consistent. Left pixels x < shift have no match: their best
    # candidate is some d <= x, while the right pixel x - d sees the true shift, so those
    # with x < shift - 1 are more than 1 px off and fail the check.
    assert consistent[..., shift:].all()
    assert not consistent[..., : shift - 1].any()


def test_matcher_validates_max_disp_and_inputs():
    with pytest.raises(ValueError, match="max_disp must be a positive integer"):
        AbsDiff(max_disp=0)
    with pytest.raises(ValueError, match="max_disp must be a positive integer"):
        AbsDiff(max_disp=3.5)
    matcher = AbsDiff(max_disp=4)
    left = torch.rand(1, 3, 8, 16)
    with pytest.raises(ValueError, match=r"differ in shape: \(1, 3, 8, 16\) vs \(1, 3, 8, 12\)"):
        matcher(left, torch.rand(1, 3, 8, 12))
    with pytest.raises(ValueError, match="must be B x 3 x H x W"):
        matcher(left[0], left[0])
    with pytest.raises(TypeError, match="float"):
        matcher(left.to(torch.uint8), left.to(torch.uint8))


def test_wrong_cost_volume_shape_breaks_the_contract():
    class Bad(revlight.Matcher):
        def cost_volume(self, left, right):
            return torch.zeros(1, self.max_disp, *left.shape[-2:])

    with pytest.raises(revlight.ContractError, match=r"\(1, 5, 8, 16\), got \(1, 4, 8, 16\)"):
        Bad(max_disp=4)(torch.rand(1, 3, 8, 16), torch.rand(1, 3, 8, 16))


def test_matcher_without_cost_volume_says_so():
    with pytest.raises(NotImplementedError, match="implements neither cost_volume"):
        revlight.Matcher(max_disp=4)(torch.rand(1, 3, 4, 8), torch.rand(1, 3, 4, 8))
