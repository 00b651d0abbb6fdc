"""The MCN's training losses in revlight.native: the loss and the disparity's gradient of
each kernel against the torch code, on maps with every border case."""

from __future__ import annotations

import pytest
import torch

from helpers import skip_without_native
from revlight import losses

pytestmark = pytest.mark.usefixtures("kernels")


@pytest.fixture
def kernels():
    skip_without_native(True)


def both(fn, pred: torch.Tensor, *args, **kwargs) -> tuple[tuple, tuple]:
    """(value, gradient of pred) by the torch code and by the kernel."""
    results = []
    for native in (False, True):
        p = pred.clone().requires_grad_()
        value = fn(p, *args, native=native, **kwargs)
        value.backward()
        results.append((value.detach(), p.grad))
    return results[0], results[1]


def assert_close(expected: tuple, got: tuple) -> None:
    torch.testing.assert_close(got[0], expected[0], rtol=1e-5, atol=1e-7)
    scale = expected[1].abs().max().clamp_min(1e-12)
    torch.testing.assert_close(got[1] / scale, expected[1] / scale, rtol=0, atol=2e-5)


SHAPES = [(2, 3, 16, 24), (1, 3, 3, 4), (3, 1, 2, 2), (2, 3, 5, 2)]


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("sign", ["per-sample", -1.0, 1.0])
def test_photometric(shape, sign):
    g = torch.Generator().manual_seed(0)
    b, c, h, w = shape
    target, source = torch.rand(shape, generator=g), torch.rand(shape, generator=g)
    # disparities that reach past both ends of the rows; none falls exactly on a pixel,
    # where the slope is one-sided (the kernel takes the right one, torch's grid_sample
    # either, as its normalised coordinates round)
    disparity = torch.rand(b, 1, h, w, generator=g) * 1.6 * w - 0.3 * w
    signs = torch.tensor([(-1.0) ** i for i in range(b)]) if sign == "per-sample" else sign

    def photometric(d, native):
        return losses.photometric(target, source, d, signs, native=native)

    expected, got = both(photometric, disparity)
    assert_close(expected, got)


def test_photometric_of_a_perfect_reconstruction_is_zero():
    """The left image of a constant-disparity pair is its right image shifted: the loss is
    0 (SSIM 1, no difference) away from the border the shift uncovers."""
    g = torch.Generator().manual_seed(1)
    right = torch.rand(1, 3, 12, 20, generator=g)
    left = torch.zeros_like(right)
    left[..., 3:] = right[..., :-3]  # left x = right x - 3
    disparity = torch.full((1, 1, 12, 20), 3.0, requires_grad=True)
    value = losses.photometric(left[..., 4:], right[..., 4:].contiguous(), disparity[..., 4:],
                               -1.0, native=True)
    reference = losses.photometric(left[..., 4:], right[..., 4:].contiguous(),
                                   disparity[..., 4:], -1.0, native=False)
    torch.testing.assert_close(value, reference, rtol=1e-5, atol=1e-7)
    interior = losses.photometric(left[..., 8:], right[..., 5:-3].contiguous(),
                                  torch.zeros(1, 1, 12, 12, requires_grad=True), -1.0,
                                  native=True)
    assert float(interior.detach()) < 1e-6


@pytest.mark.parametrize("c_over", ["all", "valid"])
@pytest.mark.parametrize("shape", [(2, 1, 16, 24), (1, 1, 3, 4), (2, 1, 1, 1)])
def test_berhu(c_over, shape):
    g = torch.Generator().manual_seed(2)
    pred = torch.rand(shape, generator=g) * 40
    target = torch.rand(shape, generator=g) * 40
    target[torch.rand(shape, generator=g) < 0.6] = 0
    target.view(-1)[0] = float("nan")
    if target.numel() > 2:
        target.view(-1)[1] = float("inf")
        target.view(-1)[2] = pred.view(-1)[2]  # an error of exactly 0
    expected, got = both(losses.berhu, pred, target, c_ratio=0.2, c_over=c_over)
    assert_close(expected, got)


def test_berhu_without_targets_is_zero_with_zero_gradients():
    pred = torch.rand(2, 1, 4, 4) * 10
    expected, got = both(losses.berhu, pred, torch.zeros(2, 1, 4, 4), c_over="all")
    assert float(got[0]) == float(expected[0]) == 0.0
    assert torch.equal(got[1], torch.zeros_like(pred))


@pytest.mark.parametrize("shape", [(2, 1, 16, 24), (1, 1, 3, 4), (2, 1, 2, 2), (1, 1, 1, 5)])
def test_smoothness_raw(shape):
    g = torch.Generator().manual_seed(3)
    pred = torch.rand(shape, generator=g) * 30
    image = torch.rand(shape[0], 3, *shape[2:], generator=g)
    expected, got = both(losses.edge_aware_smoothness_raw, pred, image)
    assert_close(expected, got)


def test_smoothness_weights_follow_an_image_changed_in_place():
    """The weights remembered for an image are recomputed once the image is written to."""
    g = torch.Generator().manual_seed(4)
    pred = torch.rand(1, 1, 8, 8, generator=g) * 10
    image = torch.rand(1, 3, 8, 8, generator=g)
    first = both(losses.edge_aware_smoothness_raw, pred, image)[1]
    image.mul_(0.1)
    expected, got = both(losses.edge_aware_smoothness_raw, pred, image)
    assert_close(expected, got)
    assert not torch.allclose(got[0], first[0])


def test_mcn_training_follows_the_same_loss_curve(monkeypatch):
    """Five Adam steps of the MCN (its training losses over all eleven maps, views flipped
    per sample) give the same losses, term by term, with the kernels as with the torch
    code."""
    import functools

    from revlight.completion import module as mcn_module

    def run() -> list[float]:
        torch.manual_seed(0)
        mcn = mcn_module.MCNModule({"name": "monoresmatch", "width": 0.125}, p=0.5)
        g = torch.Generator().manual_seed(5)
        batch = {"left": torch.rand(2, 3, 64, 128, generator=g),
                 "right": torch.rand(2, 3, 64, 128, generator=g),
                 "proxy": torch.rand(2, 1, 64, 128, generator=g) * 20,
                 "proxy_right": torch.rand(2, 1, 64, 128, generator=g) * 20,
                 "meta": {"mirrored": [False, True]}}
        optimizer = torch.optim.Adam(mcn.parameters(), 1e-3)
        curve = []
        for _ in range(5):
            optimizer.zero_grad()
            terms = mcn.losses(batch)
            terms["loss"].backward()
            optimizer.step()
            curve += [terms[key].item() for key in ("loss", "proxy", "photo", "smooth")]
        return curve

    calls = []
    for name in ("photometric", "berhu", "smoothness_raw"):  # count the kernels' calls
        kernel = getattr(losses.native_kernels, name)
        monkeypatch.setattr(losses.native_kernels, name, functools.partial(
            lambda kernel, name, *a: calls.append(name) or kernel(*a), kernel, name))
    with_kernels = run()
    # 7 left and 4 right maps a step, each term by its kernel
    assert sorted(set(calls)) == ["berhu", "photometric", "smoothness_raw"]
    assert len(calls) == 5 * 3 * 11
    for name in ("photometric", "berhu"):
        monkeypatch.setattr(mcn_module, name,
                            functools.partial(getattr(losses, name), native=False))
    monkeypatch.setitem(mcn_module.SMOOTHNESS, "raw", functools.partial(
        losses.edge_aware_smoothness_raw, native=False))
    calls.clear()
    assert run() == pytest.approx(with_kernels, rel=1e-4)
    assert not calls


def test_smoothness_raw_in_inference_mode():
    """Validation runs under torch.inference_mode, whose tensors have no version counter:
    the torch code computes the weights anew, as before the kernels."""
    g = torch.Generator().manual_seed(6)
    pred, image = torch.rand(1, 1, 8, 8, generator=g) * 10, torch.rand(1, 3, 8, 8, generator=g)
    expected = losses.edge_aware_smoothness_raw(pred, image, native=False)
    with torch.inference_mode():
        got = losses.edge_aware_smoothness_raw(pred.clone(), image.clone())
    assert float(got) == float(expected)

