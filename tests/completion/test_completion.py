"""The monoResMatch completion network: shapes, scaling, its warping and correlation, training."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

import revlight
from revlight.completion import monoresmatch
from revlight.completion.monoresmatch import (
    MonoResMatch,
    correlation_1d,
    sample_horizontal,
    warp_to_left,
    warp_to_right,
)

# The kernels of the authors' TensorFlow code (mono/monoResMatch.py of FilippoAleotti/Reversing),
# as (kernel height, kernel width, input channels, output channels) per layer, in its order.
TF_LAYERS = [
    (7, 7, 4, 64), (4, 4, 64, 32), (5, 5, 64, 128), (8, 8, 128, 32), (1, 1, 64, 32),  # stem
    (1, 1, 128, 64), (3, 3, 64, 256), (3, 3, 256, 256), (3, 3, 256, 512),
    (3, 3, 512, 512), (3, 3, 512, 512), (3, 3, 512, 512), (3, 3, 512, 1024),
    (3, 3, 1024, 1024), (3, 3, 1024, 2),  # encoder and disp6
    (4, 4, 1024, 512), (4, 4, 2, 1), (3, 3, 1025, 512), (3, 3, 512, 2),
    (4, 4, 512, 256), (4, 4, 2, 1), (3, 3, 769, 256), (3, 3, 256, 2),
    (4, 4, 256, 128), (4, 4, 2, 1), (3, 3, 385, 128), (3, 3, 128, 2),
    (4, 4, 128, 64), (4, 4, 2, 1), (3, 3, 193, 64), (3, 3, 64, 2),
    (4, 4, 64, 32), (4, 4, 2, 1), (3, 3, 97, 32), (3, 3, 32, 2),
    (4, 4, 32, 16), (4, 4, 2, 1), (3, 3, 49, 32), (3, 3, 32, 2),  # decoder, scales 5 .. 0
    (3, 3, 66, 32), (3, 3, 32, 64), (3, 3, 64, 16), (3, 3, 64, 16), (3, 3, 105, 64),
    (3, 3, 64, 128), (3, 3, 128, 128), (3, 3, 130, 1),
    (4, 4, 128, 64), (4, 4, 1, 2), (3, 3, 130, 64), (3, 3, 66, 1),
    (4, 4, 64, 32), (4, 4, 1, 2), (3, 3, 66, 32), (3, 3, 34, 1),  # refinement
]
DOCUMENTED_PARAMETERS = 42_588_993


@pytest.fixture(scope="module")
def model() -> MonoResMatch:
    torch.manual_seed(0)
    return MonoResMatch()


def inputs(batch: int = 2, height: int = 64, width: int = 128, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    image = torch.rand(batch, 3, height, width, generator=g)
    dense = 2 + 10 * torch.rand(batch, 1, height, width, generator=g)
    sparse = dense * (torch.rand(batch, 1, height, width, generator=g) < 0.05)
    return image, sparse


@pytest.mark.parametrize("train", [True, False])
def test_output_list_and_shapes(model, train):
    model.train(train)
    image, sparse = inputs()
    with torch.no_grad():
        outputs = model(image, sparse)
        left, right = model.forward_with_right(image, sparse)
    assert len(outputs) == model.initial_scales + 3 == 7
    assert len(left) == 7 and len(right) == model.initial_scales == 4
    for d in outputs + right:
        assert d.shape == (2, 1, 64, 128) and d.dtype == torch.float32
        assert d.min() >= 0  # a ReLU ends every head
    for a, b in zip(outputs, left):
        assert torch.equal(a, b)
    model.train()


def test_final_disparity_is_the_last_output_and_native_kernels_change_nothing():
    torch.manual_seed(0)
    image, sparse = inputs(batch=2)
    net = MonoResMatch(width=0.25, native=False).eval().to(memory_format=torch.channels_last)
    with torch.no_grad():
        expected = net(image, sparse)[-1]
        assert torch.equal(net.final_disparity(image, sparse), expected)
        for module in net.modules():
            if hasattr(module, "native"):
                module.native = "auto"  # the C correlation and warps, where they compile
        torch.testing.assert_close(net.final_disparity(image, sparse), expected,
                                   rtol=1e-5, atol=1e-5)


def test_all_initial_scales_and_monocular_variant():
    torch.manual_seed(0)
    image, sparse = inputs(batch=1)
    with torch.no_grad():
        assert len(MonoResMatch(initial_scales=7)(image, sparse)) == 10
        mono = MonoResMatch(in_channels=3)
        assert mono.stem.conv1[0].in_channels == 3
        assert torch.equal(mono(image, None)[-1], mono(image, sparse)[-1])


def test_validity_channel_tells_a_zero_point_from_no_point():
    """in_channels=5 feeds the mask sparse > 0 as a fifth channel; 4 cannot see it."""
    torch.manual_seed(0)
    image, sparse = inputs(batch=1)
    empty = torch.zeros_like(sparse)
    with torch.no_grad():
        four = MonoResMatch(in_channels=4, width=0.25)
        five = MonoResMatch(in_channels=5, width=0.25)
        assert five.stem.conv1[0].in_channels == 5
        # copy the shared weights so the two nets differ only by the mask's filter
        five.load_state_dict({k: (v if v.shape == five.state_dict()[k].shape
                                  else torch.cat([v, five.state_dict()[k][:, 4:]], 1))
                              for k, v in four.state_dict().items()})
        five.stem.conv1[0].weight[:, 4:] = 0.0
        torch.testing.assert_close(five(image, sparse)[-1], four(image, sparse)[-1])
        five.stem.conv1[0].weight[:, 4:] = 1.0
        changed = five(image, sparse)[-1]
        assert not torch.allclose(changed, four(image, sparse)[-1])
        # without points the mask is zero: the mask filter changes nothing
        torch.testing.assert_close(five(image, empty)[-1], four(image, empty)[-1])
    assert (sum(p.numel() for p in five.parameters())
            == sum(p.numel() for p in four.parameters()) + 7 * 7 * 16)


def test_outputs_are_the_heads_scaled_to_pixels(model):
    """Each map is its head's output times 2**scale, resized to full size (pixels at 1/2**l)."""
    captured = {}

    def keep(name):
        def hook(_module, _args, output):
            captured[name] = output.detach().clone()
        return hook

    handles = [model.estimation.disp["2"].register_forward_hook(keep("initial2")),
               model.estimation.disp["0"].register_forward_hook(keep("initial0")),
               model.refinement.r_res1.register_forward_hook(keep("refined1"))]
    try:
        image, sparse = inputs()
        with torch.no_grad():
            left, right = model.forward_with_right(image, sparse)
    finally:
        for handle in handles:
            handle.remove()
    full = F.interpolate(captured["initial2"] * 4, size=(64, 128), mode="bilinear",
                         align_corners=False)
    # left = initial scales 3, 2, 1, 0, then refined 2, 1, 0
    torch.testing.assert_close(left[1], full[:, :1])
    torch.testing.assert_close(right[1], full[:, 1:])
    torch.testing.assert_close(left[3], captured["initial0"][:, :1])
    full = F.interpolate(captured["refined1"] * 2, size=(64, 128), mode="bilinear",
                         align_corners=False)
    torch.testing.assert_close(left[5], full)


@pytest.mark.parametrize("size", [(100, 128), (64, 96)])
def test_size_not_a_multiple_of_64_raises(model, size):
    image = torch.rand(1, 3, *size)
    with pytest.raises(ValueError, match=f"{size[0]} x {size[1]}"):
        model(image, torch.zeros(1, 1, *size))


def test_bad_inputs_raise(model):
    with pytest.raises(ValueError, match="sparse"):
        model(torch.rand(1, 3, 64, 64), None)
    with pytest.raises(ValueError, match="sparse"):
        model(torch.rand(1, 3, 64, 64), torch.zeros(1, 1, 64, 128))
    with pytest.raises(ValueError, match="image"):
        model(torch.rand(1, 4, 64, 64), torch.zeros(1, 1, 64, 64))
    with pytest.raises(ValueError, match="in_channels"):
        MonoResMatch(in_channels=6)
    with pytest.raises(ValueError, match="initial_scales"):
        MonoResMatch(initial_scales=8)


def test_parameter_count_matches_the_original_layer_list(model):
    expected = sum(kh * kw * cin * cout + cout for kh, kw, cin, cout in TF_LAYERS)
    count = sum(p.numel() for p in model.parameters())
    assert count == expected == DOCUMENTED_PARAMETERS
    assert f"{DOCUMENTED_PARAMETERS:,}" in monoresmatch.__doc__
    mono = sum(p.numel() for p in MonoResMatch(in_channels=3).parameters())
    assert mono == DOCUMENTED_PARAMETERS - 7 * 7 * 64
    assert f"{mono:,}" in monoresmatch.__doc__


def naive_correlation(left, right, max_displacement):
    batch, channels, height, width = left.shape
    out = torch.zeros(batch, 2 * max_displacement + 1, height, width, dtype=left.dtype)
    for b in range(batch):
        for k, shift in enumerate(range(-max_displacement, max_displacement + 1)):
            for y in range(height):
                for x in range(width):
                    if 0 <= x + shift < width:
                        out[b, k, y, x] = (left[b, :, y, x] * right[b, :, y, x + shift]).mean()
    return out


@pytest.mark.parametrize("max_displacement", [0, 3, 9])
def test_correlation_against_naive(max_displacement):
    g = torch.Generator().manual_seed(1)
    left = torch.randn(2, 3, 2, 7, generator=g)
    right = torch.randn(2, 3, 2, 7, generator=g)
    expected = naive_correlation(left, right, max_displacement)
    torch.testing.assert_close(correlation_1d(left, right, max_displacement), expected)
    # channels-last features give the same result
    torch.testing.assert_close(correlation_1d(left.contiguous(memory_format=torch.channels_last),
                                              right.contiguous(memory_format=torch.channels_last),
                                              max_displacement), expected)


def test_correlation_gradients():
    g = torch.Generator().manual_seed(2)
    left = torch.randn(1, 2, 2, 5, generator=g, dtype=torch.float64, requires_grad=True)
    right = torch.randn(1, 2, 2, 5, generator=g, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda a, b: correlation_1d(a, b, 3), (left, right))
    # shifts beyond the width give zero planes (and zero gradients)
    assert torch.autograd.gradcheck(lambda a, b: correlation_1d(a, b, 6), (left, right))


def test_warping_against_hand_computed_shifts():
    row = torch.tensor([1.0, 4.0, 9.0, 16.0, 25.0])
    features = torch.stack([row, 10 * row]).view(1, 2, 1, 5)
    half = torch.full((1, 1, 1, 5), 0.5)
    # left view read at x - 0.5: the mean of columns x - 1 and x; column 0 reads outside
    left = warp_to_left(features, half)
    torch.testing.assert_close(left[0, 0, 0], torch.tensor([0.0, 2.5, 6.5, 12.5, 20.5]))
    torch.testing.assert_close(left[0, 1], 10 * left[0, 0])
    # right view read at x + 2: whole columns, zero past the right border
    right = warp_to_right(features, torch.full((1, 1, 1, 5), 2.0))
    torch.testing.assert_close(right[0, 0, 0], torch.tensor([9.0, 16.0, 25.0, 0.0, 0.0]))
    # a per-pixel offset: column x reads x + offset[x]
    offset = torch.tensor([0.0, 3.0, -1.0, 0.25, 0.0]).view(1, 1, 1, 5)
    sampled = sample_horizontal(features, offset)
    torch.testing.assert_close(sampled[0, 0, 0], torch.tensor([1.0, 25.0, 4.0, 18.25, 25.0]))


def test_warping_gradients():
    g = torch.Generator().manual_seed(3)
    features = torch.randn(1, 2, 2, 6, generator=g, dtype=torch.float64, requires_grad=True)
    # positions x + offset off the integers, inside the row or clearly outside (the kinks
    # where finite differences fail)
    offset = torch.tensor([[0.3, -0.6, 1.7, 0.45, -2.2, 0.8],
                           [-0.7, 0.25, -1.5, 1.1, -0.35, -4.6]], dtype=torch.float64)
    offset = offset.view(1, 1, 2, 6)
    offset.requires_grad_(True)
    assert torch.autograd.gradcheck(sample_horizontal, (features, offset))


def test_output_depends_on_the_sparse_input(model):
    image, sparse = inputs(batch=1)
    sparse = sparse.clone().requires_grad_(True)
    model.zero_grad()
    model(image, sparse)[-1].sum().backward()
    assert sparse.grad is not None and sparse.grad.abs().sum() > 0
    # the first layer's weights of the sparse channel (the fourth input channel) learn
    assert model.stem.conv1[0].weight.grad[:, 3].abs().sum() > 0
    model.zero_grad()


def test_adam_fits_one_image():
    """20 Adam steps on one image with 5% of its points given bring the L1 error well down."""
    torch.manual_seed(0)
    net = MonoResMatch()
    g = torch.Generator().manual_seed(0)
    image = torch.rand(1, 3, 64, 64, generator=g)
    target = 4 + 12 * torch.arange(64.0).view(1, 1, 1, 64).expand(1, 1, 64, 64) / 64
    sparse = target * (torch.rand(1, 1, 64, 64, generator=g) < 0.05)
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-3)
    with torch.no_grad():
        before = (net(image, sparse)[-1] - target).abs().mean().item()
    for _ in range(20):
        loss = sum((d - target).abs().mean() for d in net(image, sparse))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    with torch.no_grad():
        after = (net(image, sparse)[-1] - target).abs().mean().item()
    assert after < 0.4 * before, (before, after)


def test_registered_and_built_from_config():
    assert "monoresmatch" in revlight.available("completion")
    cfg = revlight.compose(["completion=monoresmatch"]).completion
    net = revlight.build_from_config("completion", cfg)
    assert isinstance(net, MonoResMatch)
    assert (net.in_channels, net.initial_scales, net.max_displacement) == (4, 4, 20)
