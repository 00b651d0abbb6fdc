"""Consensus distillation: input sampling, streaming moments, the A/R/C switches."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

import revlight
from revlight.consensus import Consensus, StreamingMoments, colour_jitter, pad_to_multiple, sample_points

CONF = Path(__file__).resolve().parents[1] / "conf" / "consensus"


def test_sample_points_keeps_each_point_with_probability_p():
    torch.manual_seed(0)
    proxy = torch.rand(1, 1, 200, 200) * 50 + 1
    proxy[..., :100, :] = 0  # half the pixels hold no proxy
    for p in (0.05, 0.25):
        kept = sample_points(proxy, p)
        n = int((kept > 0).sum())
        expected, sigma = 20000 * p, (20000 * p * (1 - p)) ** 0.5
        assert abs(n - expected) < 5 * sigma, (p, n)
        assert not (kept[..., :100, :] > 0).any()  # no point where there is no proxy
        assert torch.equal(kept[kept > 0], proxy[kept > 0])  # values untouched
    assert not (sample_points(proxy, 0.0) > 0).any()
    assert torch.equal(sample_points(proxy, 1.0), proxy)
    with pytest.raises(ValueError, match="probability"):
        sample_points(proxy, 1.5)


def test_streaming_moments_match_numpy():
    rng = np.random.default_rng(0)
    stack = rng.normal(3.0, 2.0, (50, 1, 7, 9)) * rng.uniform(0.1, 10, (1, 1, 7, 9))
    stats = StreamingMoments()
    start = 0
    for size in (7, 1, 13, 29):  # uneven batches
        stats.update(torch.from_numpy(stack[start:start + size]))
        start += size
    assert stats.count == 50
    np.testing.assert_allclose(stats.mean.numpy(), stack.mean(0), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(stats.variance.numpy(), stack.var(0), rtol=1e-10, atol=1e-12)
    with pytest.raises(ValueError):
        StreamingMoments().variance


def test_colour_jitter_changes_images_independently():
    torch.manual_seed(0)
    images = torch.rand(1, 3, 8, 8).expand(6, -1, -1, -1)
    assert torch.equal(colour_jitter(images, 0.0), images)
    changed = colour_jitter(images, 1.0)
    assert changed.min() >= 0 and changed.max() <= 1
    assert not torch.equal(changed[0], changed[1])  # each image its own change


def test_pad_to_multiple_replicates_image_and_zeroes_points():
    image, sparse = torch.rand(1, 3, 50, 70), torch.ones(1, 1, 50, 70)
    padded, points, size = pad_to_multiple(image, sparse, 64)
    assert size == (50, 70) and padded.shape[-2:] == (64, 128) and points.shape[-2:] == (64, 128)
    assert torch.equal(padded[..., 63, 127], image[..., 49, 69])
    assert points[..., 50:, :].sum() == 0 and points[..., :, 70:].sum() == 0


def _ramp_model(image, sparse):
    """Not mirror-symmetric: its output is the column index, whatever the input."""
    b, _, h, w = image.shape
    return [torch.arange(w, dtype=torch.float32).expand(b, 1, h, w)]


def test_flipped_inferences_are_flipped_back():
    image = torch.rand(1, 3, 4, 64)

    def red(img, sparse):
        return [img[:, :1] * 10 + 1]

    c = Consensus(n=6, gamma=None, augment=True, flip_p=1.0, colour_p=0.0, random_sampling=False)
    mean, variance = c.moments(red, image, torch.zeros(1, 1, 4, 64))
    torch.testing.assert_close(mean, image[:, :1] * 10 + 1)
    assert variance.max() < 1e-8
    # every other inference mirrored: the mean of x and W-1-x is (W-1)/2 everywhere
    c = Consensus(n=8, gamma=None, augment=True, balanced_flip=True, colour_p=0.0, batch=3)
    mean, variance = c.moments(_ramp_model, image, torch.zeros(1, 1, 4, 64))
    torch.testing.assert_close(mean, torch.full_like(mean, 31.5))
    x = torch.arange(64.0)
    torch.testing.assert_close(variance[0, 0, 0], (x - 31.5) ** 2)


def test_random_sampling_gives_each_inference_its_own_points():
    torch.manual_seed(0)
    proxy = torch.full((1, 1, 64, 64), 8.0)

    def echo(img, sparse):
        return [sparse]

    p = 0.25
    c = Consensus(n=400, gamma=None, p=p, random_sampling=True, augment=False, batch=64)
    mean, variance = c.moments(echo, torch.rand(1, 3, 64, 64), proxy)
    assert abs(mean.mean().item() - 8 * p) < 0.05
    assert abs(variance.mean().item() - 64 * p * (1 - p)) < 0.3
    # without R every inference sees all of D'
    c = Consensus(n=5, gamma=None, random_sampling=False, augment=False)
    mean, variance = c.moments(echo, torch.rand(1, 3, 64, 64), proxy)
    assert torch.equal(mean, proxy) and variance.max() == 0


def test_variance_threshold_and_sizes():
    c = Consensus(n=4, gamma=3.0, augment=False, random_sampling=False)
    mean = torch.tensor([[[[5.0, 6.0, 7.0, 0.0]]]])
    variance = torch.tensor([[[[0.0, 2.99, 3.0, 0.0]]]])
    assert c.select(mean, variance).tolist() == [[[[5.0, 6.0, 0.0, 0.0]]]]
    assert torch.equal(Consensus(gamma=None).select(mean, variance), mean)
    seen = []

    def model(img, sparse):
        seen.append(tuple(img.shape))
        return [torch.ones(img.shape[0], 1, *img.shape[-2:])]

    proxy, variance = c(model, torch.rand(1, 3, 50, 70), torch.zeros(1, 1, 50, 70))
    assert proxy.shape == (1, 1, 50, 70) and seen == [(4, 3, 64, 128)]
    with pytest.raises(ValueError):
        Consensus(n=0)
    with pytest.raises(ValueError, match="one frame"):
        c(model, torch.rand(2, 3, 64, 64), torch.zeros(2, 1, 64, 64))


@pytest.mark.parametrize("option", sorted(p.stem for p in CONF.glob("*.yaml")))
def test_every_table1_configuration_builds_and_runs(option):
    cfg = revlight.compose([f"consensus={option}"]).consensus  # a preset is a delta of arc
    consensus = revlight.build_from_config("consensus", cfg)
    expected = {"arc": (True, True, True), "rc": (True, False, True), "ac": (False, True, True),
                "r": (True, False, False), "plain": (False, False, False)}[option]
    assert (consensus.random_sampling, consensus.augment, consensus.gamma is not None) == expected
    assert consensus.n == (50 if expected[2] else 1)
    consensus.n = min(consensus.n, 3)
    torch.manual_seed(0)
    proxy = torch.zeros(1, 1, 64, 64)
    proxy[..., ::4, ::4] = 5.0
    net = revlight.build("completion", "monoresmatch").eval()
    out, variance = consensus(net, torch.rand(1, 3, 64, 64), proxy)
    assert out.shape == variance.shape == (1, 1, 64, 64)
    assert torch.isfinite(out).all() and (variance >= 0).all()


def test_colour_change_once_per_frame_or_per_inference():
    """colour=frame (the code): one change shared by all inferences, so a model that reads
    the colours agrees with itself; colour=inference: each draws its own; colour_p=0: none."""
    image = torch.rand(1, 3, 8, 16, generator=torch.Generator().manual_seed(1)) * 0.5 + 0.25
    proxy = torch.zeros(1, 1, 8, 16)

    def red(images, points):
        return [images[:, :1] * 10]

    common = dict(n=6, gamma=None, random_sampling=False, augment=True, flip_p=0.0, batch=4,
                  multiple=8)
    g = torch.Generator().manual_seed(2)
    mean, variance = Consensus(colour="frame", **common).moments(red, image, proxy, g)
    assert float(variance.max()) < 1e-9
    assert not torch.allclose(mean, image[:, :1] * 10)  # the colours did change
    g = torch.Generator().manual_seed(2)
    _, variance = Consensus(colour="inference", colour_p=1.0, **common).moments(red, image, proxy, g)
    assert float(variance.mean()) > 1e-4
    mean, _ = Consensus(colour="frame", colour_p=0.0, **common).moments(red, image, proxy, g)
    assert torch.allclose(mean, image[:, :1] * 10)
    with pytest.raises(ValueError, match="colour must be one of frame, inference"):
        Consensus(colour="pixel")
