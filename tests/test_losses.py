"""Losses against hand-computed values; empty targets give zero loss and no NaN."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from revlight.losses import (
    berhu,
    edge_aware_smoothness,
    photometric,
    reconstruction_error,
    ssim,
    sample_along_rows,
    weighted_smooth_l1,
)


def test_berhu_by_hand():
    pred = torch.tensor([[[[1.0, 2.0, 3.0, 9.0]]]])
    target = torch.tensor([[[[1.5, 2.0, 13.0, 0.0]]]])  # the last pixel has no target
    # errors 0.5, 0, 10 -> c = 2: 0.5, 0, (100 + 4) / 4 = 26
    assert berhu(pred, target).item() == pytest.approx((0.5 + 0 + 26) / 3)


def test_weighted_smooth_l1_by_hand_and_empty():
    target = torch.tensor([[[[2.0, 0.0]]]])
    a = torch.tensor([[[[2.5, 7.0]]]], requires_grad=True)  # error 0.5 -> 0.125
    b = torch.tensor([[[[4.0, 7.0]]]], requires_grad=True)  # error 2 -> 1.5
    loss = weighted_smooth_l1([a, b], target, [0.5, 1.0])
    assert loss.item() == pytest.approx((0.5 * 0.125 + 1.5) / 2)
    empty = weighted_smooth_l1([a, b], torch.zeros_like(target), [0.5, 1.0])
    empty.backward()
    assert empty.item() == 0 and torch.isfinite(a.grad).all() and a.grad.abs().sum() == 0
    with pytest.raises(ValueError, match="weights"):
        weighted_smooth_l1([a], target, [1.0, 1.0])
    assert berhu(a, torch.zeros_like(target)).item() == 0


@pytest.mark.parametrize("align_corners", [True, False])
def test_warp_shifts_by_the_disparity(align_corners):
    right = torch.arange(10.0).view(1, 1, 1, 10).expand(1, 1, 3, 10).contiguous()
    disp = torch.full((1, 1, 3, 10), 2.0)
    left = sample_along_rows(right, disp, align_corners=align_corners)  # samples x - 2
    assert torch.allclose(left[..., 2:], right[..., :-2], atol=1e-5)
    half = sample_along_rows(right, torch.full_like(disp, 0.5), sign=1.0, align_corners=align_corners)
    assert torch.allclose(half[..., :-1], right[..., :-1] + 0.5, atol=1e-5)


def test_photometric_is_zero_for_the_true_disparity_and_sign_per_sample():
    torch.manual_seed(0)
    right = torch.rand(1, 3, 16, 32)
    left = torch.roll(right, 3, dims=-1)  # left x = right x - 3
    d = torch.full((1, 1, 16, 32), 3.0)
    err = reconstruction_error(left, sample_along_rows(right, d))
    assert err[..., 4:-1].max() < 1e-5
    assert ssim(left, left).min() > 0.999
    # a mirrored pair (views kept) matches at x + d: per-sample signs pick the direction
    pair_l, pair_r = torch.cat([left, left.flip(-1)]), torch.cat([right, right.flip(-1)])
    sign = torch.tensor([-1.0, 1.0])
    d2 = d.expand(2, -1, -1, -1)
    good = photometric(pair_l, pair_r, d2, sign)
    bad = photometric(pair_l, pair_r, d2, -sign)
    assert good < 0.2 * bad  # only the columns warped from outside the image differ
    mirrored = reconstruction_error(pair_l[1:], sample_along_rows(pair_r[1:], d, sign=1.0))
    assert mirrored[..., 1:-4].max() < 1e-5


def test_smoothness_ignores_scale_and_follows_edges():
    image = torch.zeros(1, 3, 8, 8)
    image[..., 4:] = 1.0  # an image edge between columns 3 and 4
    step = torch.ones(1, 1, 8, 8)
    step[..., 4:] = 3.0
    other = torch.ones(1, 1, 8, 8)
    other[..., 2:] = 3.0  # the same step off the edge
    assert edge_aware_smoothness(step, image) < edge_aware_smoothness(other, image)
    assert edge_aware_smoothness(step * 5, image).item() == pytest.approx(
        edge_aware_smoothness(step, image).item(), rel=1e-5)
    assert edge_aware_smoothness(torch.full((1, 1, 8, 8), 4.0), image) == 0


def _ssim_reference(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """SSIM of each pixel from its reflected 3 x 3 window, one window at a time."""
    c1, c2 = 0.01 ** 2, 0.03 ** 2
    xp = np.pad(x, ((0, 0), (0, 0), (1, 1), (1, 1)), mode="reflect")
    yp = np.pad(y, ((0, 0), (0, 0), (1, 1), (1, 1)), mode="reflect")
    out = np.empty_like(x)
    for i in range(x.shape[2]):
        for j in range(x.shape[3]):
            a, b = xp[:, :, i:i + 3, j:j + 3], yp[:, :, i:i + 3, j:j + 3]
            mx, my = a.mean((2, 3)), b.mean((2, 3))
            vx, vy = a.var((2, 3)), b.var((2, 3))
            cov = (a * b).mean((2, 3)) - mx * my
            out[:, :, i, j] = (2 * mx * my + c1) * (2 * cov + c2) / ((mx ** 2 + my ** 2 + c1) * (vx + vy + c2))
    return np.clip(out, -1, 1)


def test_ssim_matches_windowed_statistics():
    rng = np.random.default_rng(3)
    x = rng.random((2, 3, 7, 9))
    y = np.clip(x + 0.2 * rng.standard_normal(x.shape), 0, 1)
    got = ssim(torch.from_numpy(x), torch.from_numpy(y)).numpy()
    np.testing.assert_allclose(got, _ssim_reference(x, y), atol=1e-10)
    # gradients reach both images
    xt, yt = torch.from_numpy(x).requires_grad_(), torch.from_numpy(y).requires_grad_()
    ssim(xt, yt).mean().backward()
    assert xt.grad.abs().sum() > 0 and yt.grad.abs().sum() > 0


def test_ssim_written_out_gradient_of_a_reconstruction_is_autograds():
    # x fixed, y reconstructed: the written-out backward; against autograd through the
    # forward's steps (x requiring a gradient too takes that path), and a finite-difference
    # check, with values outside [-1, 1] before the clamp (y = -x in places)
    rng = np.random.default_rng(4)
    x = torch.from_numpy(rng.random((2, 3, 6, 8)))
    y = torch.from_numpy(np.clip(x.numpy() + 0.3 * rng.standard_normal(x.shape), 0, 1))
    y[:, :, :2] = 1 - x[:, :, :2]
    upstream = torch.from_numpy(rng.standard_normal(x.shape))
    written = y.clone().requires_grad_()
    (got,) = torch.autograd.grad(ssim(x, written), written, upstream)
    both = x.clone().requires_grad_(), y.clone().requires_grad_()
    (expected,) = torch.autograd.grad(ssim(*both), both[1], upstream)
    torch.testing.assert_close(got, expected, rtol=1e-10, atol=1e-12)
    assert torch.autograd.gradcheck(lambda t: ssim(x, t), (y.clone().requires_grad_(),))


def test_berhu_c_over_every_pixel_as_the_authors_code():
    from revlight.losses import berhu

    pred = torch.tensor([[[[1.0, 2.0, 10.0, 3.0]]]])
    target = torch.tensor([[[[2.0, 0.0, 0.0, 2.0]]]])  # two proxies, errors 1 and 1
    # valid: c = 0.2 x 1, both errors beyond it: (1 + 0.04) / 0.4 each
    assert berhu(pred, target).item() == pytest.approx(1.04 / 0.4)
    # all: the largest error is the unlabelled pixel's prediction, 10: c = 2, both in the L1 part
    assert berhu(pred, target, c_over="all").item() == pytest.approx(1.0)
    with pytest.raises(ValueError, match="c_over must be one of all, valid"):
        berhu(pred, target, c_over="some")


def test_raw_smoothness_adds_the_weighted_gradients_before_the_absolute_value():
    from revlight.losses import edge_aware_smoothness, edge_aware_smoothness_raw

    image = torch.zeros(1, 3, 2, 2)  # flat: every weight is 1
    d = torch.tensor([[[[0.0, 2.0], [2.0, 4.0]]]])
    # dx: [-2, 0; -2, 0], dy: [-2, -2; 0, 0]: |sum| = [4, 2; 2, 0], mean 2
    assert edge_aware_smoothness_raw(d, image).item() == pytest.approx(2.0)
    # in pixels: doubling the disparities doubles it (the normalised form does not change)
    assert edge_aware_smoothness_raw(2 * d, image).item() == pytest.approx(4.0)
    assert edge_aware_smoothness(2 * d, image).item() == pytest.approx(
        edge_aware_smoothness(d, image).item())


def test_the_proxy_loss_leaves_out_proxies_beyond_max_disp_only_when_asked():
    from revlight.losses import ProxyLoss

    target = torch.tensor([[[[10.0, 20.0, 60.0, 0.0]]]])
    pred = torch.tensor([[[[11.0, 20.0, 48.0, 5.0]]]])
    authors = ProxyLoss()
    authors.max_disp = 48
    # smooth L1 (beta 1) over the three valid pixels: 0.5, 0, 11.5
    assert float(authors([pred], target)) == pytest.approx(12.0 / 3)
    masked = ProxyLoss(max_disp_mask=True)
    masked.max_disp = 48
    assert float(masked([pred], target)) == pytest.approx(0.5 / 2)  # 60 px left out
    masked.max_disp = None  # a network without a max_disp: nothing to leave out
    assert float(masked([pred], target)) == pytest.approx(12.0 / 3)
