"""monoResMatch as the monocular completion network (MCN) of "Reversing the cycle".

monoResMatch (Tosi, Aleotti, Poggi, Mattoccia, CVPR 2019) estimates disparity from one image
and refines it with a stereo-like matching step against a right view it synthesises itself.
"Reversing the cycle" (Aleotti et al., ECCV 2020) uses it as its MCN with one more input
channel: the sparse proxy disparities. This is a PyTorch rewrite of the layer list of the
authors' TensorFlow code (``fabiotosi92/monoResMatch-Tensorflow`` and the MCN of
``FilippoAleotti/Reversing``, ``mono/monoResMatch.py``).

Architecture (every convolution and transposed convolution, the disparity heads included,
is followed by a ReLU; scale l means 1 / 2**l of the input size)::

    stem          conv1 7x7/2 (4 -> 64, scale 1)      conv2 5x5/2 (64 -> 128, scale 2)
                  up_conv1 4x4 up 2 (64 -> 32)        up_conv2 8x8 up 4 (128 -> 32)
                  up_conv12 1x1 (64 -> 32, scale 0): the full-resolution shared features
    estimation    conv_redir 1x1 (128 -> 64), then 3x3 pairs (stride 2, stride 1):
                  conv3 256, conv4 512, conv5 512, conv6 1024 (scale 6 = 1/64)
                  disp6 3x3 (1024 -> 2); for l = 5 .. 0: upconv_l 4x4 up 2, updisp_l 4x4 up 2
                  (2 -> 1), iconv_l 3x3 over [upconv_l, updisp_l, skip_l] (skips conv5_1,
                  conv4_1, conv3_1, conv2, conv1, up_conv12), disp_l 3x3 (-> 2: left, right)
                  decoder widths 512, 256, 128, 64, 32, 32 at scales 5 .. 0
    refinement    features of the right view synthesised with the right disparities
                  (conv1 at scale 1 with disp1, up_conv12 at scale 0 with disp0), the latter
                  warped back with the left disparities; r_conv0 3x3 over [|up_conv12 - back
                  warped|, disp0, up_conv12] (-> 32), r_conv1 3x3/2 (-> 64);
                  c_conv1a, c_conv1b 3x3 (64 -> 16) on conv1 and its synthesised right view,
                  correlation of +-20 px at scale 1 (41 channels, mean over features);
                  r_conv1_1 3x3 over [correlation, r_conv1] (-> 64), r_conv2 3x3/2 (-> 128),
                  r_conv2_1 (-> 128); r_res2 3x3 over [r_conv2_1, disp2] (-> 1, scale 2);
                  two up steps (r_upconv 4x4 up 2, r_upres 4x4 up 2 (1 -> 2), r_iconv 3x3 over
                  [r_upconv, r_upres, r_conv1_1 or r_conv0], r_res over [r_iconv, disp_l])
                  give r_res1 (scale 1) and r_res0 (scale 0, the final output)

Disparities: every head predicts disparities in pixels of its own scale (the original feeds
them, unscaled, to its feature warping at that scale; nothing is a fraction of the width).
The outputs are multiplied by 2**l and resized bilinearly to the input size, so every map
returned is in pixels of the input width, as in the original's outputs. The sparse channel is
fed raw, in pixels of the input width, 0 where there is no point, as the original does (it
resizes its proxies to the network's input size and rescales their values by the width
ratio: a caller that resizes the sparse map must do the same).

Parameter count: 42,588,993 with ``in_channels=4`` and ``max_displacement=20`` (42,585,857
with ``in_channels=3``, the original monocular network; 42,592,129 with ``in_channels=5``,
where a validity mask of the sparse points is a fifth input channel, not in the paper).

Identical to the original: the layer list, kernel sizes, strides, channel widths, the ReLU
after every layer, the separate (not shared) weights of c_conv1a and c_conv1b, the warping
convention (left view sampled at x - d, right view at x + d, zero outside the image), the
correlation (mean over channels of left(x) * right(x + s), s = -20 .. 20, zero padded), the
scaling of outputs to pixels, zero biases and Glorot-scaled normal weights (the original draws
them from a truncated normal of about the same variance).
Different: the input has 4 channels (RGB + sparse) as in the Reversing MCN, where
monoResMatch's own code has 3 (``in_channels=3`` gives it back); convolutions pad
symmetrically (TensorFlow's "SAME" pads one more pixel on the bottom and right at stride 2);
the final resize uses PyTorch's half-pixel bilinear mapping rather than TensorFlow 1's
corner-anchored one; the warping reads the last column at x = W - 1 exactly, where the
original's sampler returns 0; by default only the four finest initial scales are returned, as
the authors' training loss uses (``scales_initial=4``), while all seven heads are computed
because each feeds the next finer decoder stage.
"""

from __future__ import annotations

import functools
from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from revlight import native as native_kernels

#: How many times the input is halved down to the coarsest disparity head (1/64).
DOWNSAMPLING = 64
#: Initial-estimation heads (scales 0 .. 6) and refined heads (scales 0 .. 2).
INITIAL_SCALES = 7
REFINED_SCALES = 3

# Decoder of the initial estimation, per scale l = 5 .. 0: (input width of upconv_l, its
# output width, width of the encoder skip, width of iconv_l).
_DECODER = {
    5: (1024, 512, 512, 512),
    4: (512, 256, 512, 256),
    3: (256, 128, 256, 128),
    2: (128, 64, 128, 64),
    1: (64, 32, 64, 32),
    0: (32, 16, 32, 32),
}


def _channels(n: int, width: float) -> int:
    """A layer's channels at a width multiplier (at least 4)."""
    return max(4, int(round(n * width)))


def _conv(in_channels: int, out_channels: int, kernel: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(in_channels, out_channels, kernel, stride, padding=kernel // 2),
        nn.ReLU(inplace=True),
    )


def _upconv(in_channels: int, out_channels: int, kernel: int = 4, stride: int = 2) -> nn.Sequential:
    # padding (kernel - stride) / 2 makes the output exactly stride times the input, like
    # TensorFlow's "SAME" transposed convolution.
    return nn.Sequential(
        nn.ConvTranspose2d(in_channels, out_channels, kernel, stride,
                           padding=(kernel - stride) // 2),
        nn.ReLU(inplace=True),
    )


def sample_horizontal(features: Tensor, offset: Tensor, native: bool | str = False) -> Tensor:
    """Sample each row of ``features`` at ``x + offset``, linearly, zero outside the row.

    Output pixel (y, x) takes the value at horizontal position ``x + offset(y, x)`` of row y,
    interpolated between its two neighbouring columns; positions outside ``[0, W - 1]`` give
    0 (as the original's sampler). Gradients reach both ``features`` and ``offset``.

    Args:
        features: B x C x H x W.
        offset: B x 1 x H x W, in pixels of this width.
        native: whether channels-last float32 CPU features are sampled by
            :mod:`revlight.native`'s C kernels, forward and backward (the same values, the
            gradients up to the order of their sums): "auto", true or false (the torch code
            here).

    Returns:
        B x C x H x W.
    """
    batch, channels, height, width = features.shape
    if offset.shape != (batch, 1, height, width):
        raise ValueError(f"offset must be {batch} x 1 x {height} x {width}, got "
                         f"{tuple(offset.shape)}")
    if (native is not False and features.dtype == offset.dtype == torch.float32
            and channels > 1 and not features.is_contiguous()
            and features.is_contiguous(memory_format=torch.channels_last)
            and native_kernels.use(native, features, offset)):
        if torch.is_grad_enabled() and (features.requires_grad or offset.requires_grad):
            return _NativeWarp.apply(features, offset)
        return native_kernels.warp_channels_last(features, offset)
    columns = torch.arange(width, device=features.device, dtype=features.dtype)
    position = columns + offset
    # Clamping the left neighbour to W - 2 makes x = W - 1 exactly read the last column.
    left = position.detach().floor().clamp(0, max(width - 2, 0))
    weight = position - left
    index = left.long()
    shape = (batch, channels, height, width)
    value_left = features.gather(3, index.expand(shape))
    value_right = features.gather(3, (index + 1).clamp(max=width - 1).expand(shape))
    inside = (position >= 0) & (position <= width - 1)
    return torch.where(inside, value_left + weight * (value_right - value_left),
                       torch.zeros((), dtype=features.dtype, device=features.device))


def warp_to_left(right_features: Tensor, left_disparity: Tensor,
                 native: bool | str = False) -> Tensor:
    """The left view synthesised from right-view features: ``out(x) = right(x - d_L(x))``.

    Args:
        right_features: B x C x H x W, right view.
        left_disparity: B x 1 x H x W, left-view disparities in pixels of this width.
        native: as :func:`sample_horizontal`'s.

    Returns:
        B x C x H x W in left-view coordinates.
    """
    return sample_horizontal(right_features, -left_disparity, native)


def warp_to_right(left_features: Tensor, right_disparity: Tensor,
                  native: bool | str = False) -> Tensor:
    """The right view synthesised from left-view features: ``out(x) = left(x + d_R(x))``.

    Args:
        left_features: B x C x H x W, left view.
        right_disparity: B x 1 x H x W, right-view disparities in pixels of this width.
        native: as :func:`sample_horizontal`'s.

    Returns:
        B x C x H x W in right-view coordinates.
    """
    return sample_horizontal(left_features, right_disparity, native)


def correlation_1d(left: Tensor, right: Tensor, max_displacement: int,
                   native: bool | str = False) -> Tensor:
    """Horizontal correlation: channel k holds mean_c left(x) * right(x + k - max_displacement).

    ``right`` is zero outside the image. One shift at a time, each the product of the two
    overlapping column ranges summed over the channels: no B x C x H x shifts x W temporary,
    and the backward pass is as small (the overlapping views are all it keeps). The features
    are read channels-first (a channels-last input is copied once), so the channel sums run
    over contiguous planes.

    Args:
        left: B x C x H x W.
        right: B x C x H x W.
        max_displacement: the largest |shift| in pixels (20 in monoResMatch).
        native: whether float32 CPU features are correlated, forward and backward, by
            :mod:`revlight.native`'s C kernels (each row's shifts in one loop, the channels
            added in the same order): "auto", true or false (the torch code here).

    Returns:
        B x (2 * max_displacement + 1) x H x W, shifts from -max_displacement to
        +max_displacement.
    """
    if left.shape != right.shape:
        raise ValueError(f"correlation of tensors of different shapes: {tuple(left.shape)}"
                         f" and {tuple(right.shape)}")
    if max_displacement < 0:
        raise ValueError(f"max_displacement must be >= 0, got {max_displacement}")
    if (left.dtype == right.dtype == torch.float32 and left.dim() == 4
            and native_kernels.use(native, left, right)):
        last = left.shape[1] > 1 and left.is_contiguous(memory_format=torch.channels_last)
        return _NativeCorrelation.apply(left.contiguous(), right.contiguous(), max_displacement,
                                        last and not left.is_contiguous())
    left, right = left.contiguous(), right.contiguous()
    batch, channels, height, width = left.shape
    zero = left.new_zeros(batch, height, width)
    planes = []
    for shift in range(-max_displacement, max_displacement + 1):
        overlap = width - abs(shift)
        if overlap <= 0:
            planes.append(zero)
            continue
        if shift >= 0:  # left x in [0, W - s) meets right x + s
            product = (left[..., :overlap] * right[..., shift:]).sum(1)
            planes.append(F.pad(product, (0, shift)))
        else:  # left x in [-s, W) meets right x + s
            product = (left[..., -shift:] * right[..., :overlap]).sum(1)
            planes.append(F.pad(product, (-shift, 0)))
    return torch.stack(planes, 1) / channels


class _NativeCorrelation(torch.autograd.Function):
    """correlation_1d by the C kernels, with their gradient."""

    @staticmethod
    def forward(ctx: Any, left: Tensor, right: Tensor, max_displacement: int,
                channels_last: bool) -> Tensor:
        ctx.save_for_backward(left, right)
        ctx.max_displacement = max_displacement
        return native_kernels.correlation(left, right, max_displacement, channels_last)

    @staticmethod
    def backward(ctx: Any, grad: Tensor) -> tuple[Tensor, Tensor, None, None]:
        left, right = ctx.saved_tensors
        grad_left, grad_right = native_kernels.correlation_backward(
            left, right, grad.to(torch.float32), ctx.max_displacement)
        return grad_left, grad_right, None, None


class _NativeWarp(torch.autograd.Function):
    """sample_horizontal of channels-last features by the C kernels, with their gradient."""

    @staticmethod
    def forward(ctx: Any, features: Tensor, offset: Tensor) -> Tensor:
        ctx.save_for_backward(features, offset)
        return native_kernels.warp_channels_last(features, offset)

    @staticmethod
    def backward(ctx: Any, grad: Tensor) -> tuple[Tensor, Tensor]:
        features, offset = ctx.saved_tensors
        grad_features, grad_offset = native_kernels.warp_channels_last_backward(
            features, offset, grad)
        return grad_features, grad_offset.to(offset.dtype)


class StemBlock(nn.Module):
    """Shared features at scales 1, 2 and full resolution.

    Args:
        in_channels: input channels (4: RGB + sparse disparities).
    """

    def __init__(self, in_channels: int = 4, width: float = 1.0) -> None:
        super().__init__()
        c = functools.partial(_channels, width=width)
        self.conv1 = _conv(in_channels, c(64), 7, 2)
        self.up_conv1 = _upconv(c(64), c(32), 4, 2)
        self.conv2 = _conv(c(64), c(128), 5, 2)
        self.up_conv2 = _upconv(c(128), c(32), 8, 4)
        self.up_conv12 = _conv(2 * c(32), c(32), 1)

    def forward(self, x: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """Features of an input B x in_channels x H x W.

        Returns:
            conv1 B x 64 x H/2 x W/2, conv2 B x 128 x H/4 x W/4, up_conv12 B x 32 x H x W.
        """
        conv1 = self.conv1(x)
        conv2 = self.conv2(conv1)
        up_conv12 = self.up_conv12(torch.cat([self.up_conv1(conv1), self.up_conv2(conv2)], 1))
        return conv1, conv2, up_conv12


class InitialEstimation(nn.Module):
    """DispNet-like encoder-decoder with left and right disparity heads at scales 6 .. 0."""

    def __init__(self, width: float = 1.0) -> None:
        super().__init__()
        c = functools.partial(_channels, width=width)
        self.conv_redir = _conv(c(128), c(64), 1)
        self.conv3, self.conv3_1 = _conv(c(64), c(256), 3, 2), _conv(c(256), c(256), 3)
        self.conv4, self.conv4_1 = _conv(c(256), c(512), 3, 2), _conv(c(512), c(512), 3)
        self.conv5, self.conv5_1 = _conv(c(512), c(512), 3, 2), _conv(c(512), c(512), 3)
        self.conv6, self.conv6_1 = _conv(c(512), c(1024), 3, 2), _conv(c(1024), c(1024), 3)
        self.disp6 = _conv(c(1024), 2, 3)
        self.upconv = nn.ModuleDict()
        self.updisp = nn.ModuleDict()
        self.iconv = nn.ModuleDict()
        self.disp = nn.ModuleDict()
        for level, (up_in, up_out, skip, out) in _DECODER.items():
            self.upconv[str(level)] = _upconv(c(up_in), c(up_out))
            self.updisp[str(level)] = _upconv(2, 1)
            self.iconv[str(level)] = _conv(c(up_out) + 1 + c(skip), c(out), 3)
            self.disp[str(level)] = _conv(c(out), 2, 3)

    def forward(self, conv1: Tensor, conv2: Tensor, up_conv12: Tensor) -> list[Tensor]:
        """Disparities from the stem's features (see :meth:`StemBlock.forward`).

        Returns:
            Seven maps, index l = scale l (finest first): B x 2 x H/2**l x W/2**l, channel 0
            the left view's and 1 the right view's disparities, in pixels of scale l.
        """
        conv3_1 = self.conv3_1(self.conv3(self.conv_redir(conv2)))
        conv4_1 = self.conv4_1(self.conv4(conv3_1))
        conv5_1 = self.conv5_1(self.conv5(conv4_1))
        x = self.conv6_1(self.conv6(conv5_1))
        skips = {5: conv5_1, 4: conv4_1, 3: conv3_1, 2: conv2, 1: conv1, 0: up_conv12}
        disps = {6: self.disp6(x)}
        for level in _DECODER:
            key = str(level)
            x = self.iconv[key](torch.cat(
                [self.upconv[key](x), self.updisp[key](disps[level + 1]), skips[level]], 1))
            disps[level] = self.disp[key](x)
        return [disps[level] for level in range(INITIAL_SCALES)]


class Refinement(nn.Module):
    """Refines the initial left disparities by matching against a synthesised right view.

    Args:
        max_displacement: the correlation's largest |shift| at scale 1 (20 px).
        width: multiplier of every layer's channels.
        native: the correlation's and the warps' ``native`` (see :func:`correlation_1d`,
            :func:`sample_horizontal`).
    """

    def __init__(self, max_displacement: int = 20, width: float = 1.0,
                 native: bool | str = "auto") -> None:
        super().__init__()
        c = functools.partial(_channels, width=width)
        self.max_displacement = max_displacement
        self.native = native_kernels.check_native(native)
        shifts = 2 * max_displacement + 1
        self.r_conv0 = _conv(c(32) + 2 + c(32), c(32), 3)
        self.r_conv1 = _conv(c(32), c(64), 3, 2)
        self.c_conv1a = _conv(c(64), c(16), 3)
        self.c_conv1b = _conv(c(64), c(16), 3)
        self.r_conv1_1 = _conv(shifts + c(64), c(64), 3)
        self.r_conv2 = _conv(c(64), c(128), 3, 2)
        self.r_conv2_1 = _conv(c(128), c(128), 3)
        self.r_res2 = _conv(c(128) + 2, 1, 3)
        self.r_upconv1 = _upconv(c(128), c(64))
        self.r_upres2 = _upconv(1, 2)
        self.r_iconv1 = _conv(c(64) + 2 + c(64), c(64), 3)
        self.r_res1 = _conv(c(64) + 2, 1, 3)
        self.r_upconv0 = _upconv(c(64), c(32))
        self.r_upres1 = _upconv(1, 2)
        self.r_iconv0 = _conv(c(32) + 2 + c(32), c(32), 3)
        self.r_res0 = _conv(c(32) + 2, 1, 3)

    def forward(self, conv1: Tensor, up_conv12: Tensor, disps: list[Tensor]) -> list[Tensor]:
        """Refined left disparities.

        Args:
            conv1: B x 64 x H/2 x W/2, the stem's scale-1 features.
            up_conv12: B x 32 x H x W, the stem's full-resolution features.
            disps: the initial estimation's maps (finest first); scales 0, 1 and 2 are used.

        Returns:
            Three maps, index l = scale l (finest first): B x 1 x H/2**l x W/2**l, left-view
            disparities in pixels of scale l.
        """
        disp0, disp1, disp2 = disps[:3]
        conv1_right = warp_to_right(conv1, disp1[:, 1:2], self.native)
        up_right = warp_to_right(up_conv12, disp0[:, 1:2], self.native)
        # The features taken to the right view and back with the initial disparities
        # differ from the originals where those disparities are wrong or occluded.
        up_back = warp_to_left(up_right, disp0[:, :1], self.native)
        r_conv0 = self.r_conv0(torch.cat([(up_conv12 - up_back).abs(), disp0, up_conv12], 1))
        r_conv1 = self.r_conv1(r_conv0)
        corr = correlation_1d(self.c_conv1a(conv1), self.c_conv1b(conv1_right),
                              self.max_displacement, self.native)
        r_conv1_1 = self.r_conv1_1(torch.cat([corr, r_conv1], 1))
        r_conv2_1 = self.r_conv2_1(self.r_conv2(r_conv1_1))
        r_res2 = self.r_res2(torch.cat([r_conv2_1, disp2], 1))
        r_iconv1 = self.r_iconv1(torch.cat(
            [self.r_upconv1(r_conv2_1), self.r_upres2(r_res2), r_conv1_1], 1))
        r_res1 = self.r_res1(torch.cat([r_iconv1, disp1], 1))
        r_iconv0 = self.r_iconv0(torch.cat(
            [self.r_upconv0(r_iconv1), self.r_upres1(r_res1), r_conv0], 1))
        r_res0 = self.r_res0(torch.cat([r_iconv0, disp0], 1))
        return [r_res0, r_res1, r_res2]


class MonoResMatch(nn.Module):
    """monoResMatch with a sparse-disparity input: the MCN of "Reversing the cycle".

    ``forward`` returns the left-view disparities at full input resolution, in pixels,
    coarse to fine: the ``initial_scales`` finest initial estimates (scale
    ``initial_scales - 1`` first), then the refined scales 2, 1, 0; the last map is the
    network's output. :meth:`forward_with_right` adds the initial estimation's right-view
    disparities, which a photometric loss needs.

    Args:
        in_channels: 4 for RGB + sparse disparities (the MCN), 5 for RGB + sparse
            disparities + their validity mask (1 where there is a point: a point at disparity
            0 and no point then read differently; not in the paper), 3 for the original
            monocular monoResMatch (``sparse`` is then ignored).
        initial_scales: how many initial-estimation scales to return, finest first counted
            (1 .. 7); the authors' loss uses 4. All seven heads are always computed.
        max_displacement: largest |shift| of the refinement's correlation, in pixels at half
            resolution (20 in the original).
        width: multiplier of every layer's channels (1.0: the original network; 0.25 gives
            about 1/16 of the parameters and of the work, for small CPU runs).
        native: whether the refinement's correlation and warps of float32 CPU features
            (forward and backward) run in :mod:`revlight.native`'s C kernels ("auto": where
            they compile; the same numbers up to float rounding), or the torch code (false).
    """

    def __init__(self, in_channels: int = 4, initial_scales: int = 4,
                 max_displacement: int = 20, width: float = 1.0,
                 native: bool | str = "auto") -> None:
        super().__init__()
        if in_channels not in (3, 4, 5):
            raise ValueError(f"in_channels must be 4 (RGB + sparse), 5 (RGB + sparse + "
                             f"validity) or 3 (RGB), got {in_channels}")
        if not 1 <= initial_scales <= INITIAL_SCALES:
            raise ValueError(f"initial_scales must be in 1 .. {INITIAL_SCALES}, got "
                             f"{initial_scales}")
        if max_displacement < 0:
            raise ValueError(f"max_displacement must be >= 0, got {max_displacement}")
        if not width > 0:
            raise ValueError(f"width must be positive, got {width}")
        self.width = float(width)
        self.in_channels = in_channels
        self.initial_scales = initial_scales
        self.max_displacement = max_displacement
        self.stem = StemBlock(in_channels, width)
        self.estimation = InitialEstimation(width)
        self.refinement = Refinement(max_displacement, width, native)
        self.reset_parameters()

    def extra_repr(self) -> str:
        return (f"in_channels={self.in_channels}, initial_scales={self.initial_scales}, "
                f"max_displacement={self.max_displacement}, width={self.width}")

    def reset_parameters(self) -> None:
        """Glorot-normal weights and zero biases, as the original initialises its layers."""
        for module in self.modules():
            if isinstance(module, (nn.Conv2d, nn.ConvTranspose2d)):
                nn.init.xavier_normal_(module.weight)
                nn.init.zeros_(module.bias)

    def _check(self, image: Tensor, sparse: Tensor | None) -> None:
        if image.dim() != 4 or image.shape[1] != 3:
            raise ValueError(f"image must be B x 3 x H x W, got {tuple(image.shape)}")
        batch, _, height, width = image.shape
        if height % DOWNSAMPLING or width % DOWNSAMPLING:
            raise ValueError(
                f"MonoResMatch needs H and W multiples of {DOWNSAMPLING}, got {height} x "
                f"{width}; pad the input (e.g. to "
                f"{-(-height // DOWNSAMPLING) * DOWNSAMPLING} x "
                f"{-(-width // DOWNSAMPLING) * DOWNSAMPLING}) and crop the outputs")
        if self.in_channels > 3:
            if sparse is None or sparse.shape != (batch, 1, height, width):
                got = None if sparse is None else tuple(sparse.shape)
                raise ValueError(f"sparse must be {batch} x 1 x {height} x {width}, got {got}")

    def _input(self, image: Tensor, sparse: Tensor | None) -> Tensor:
        """The first layer's input: the image, then the sparse channels in_channels asks for."""
        x = image
        if self.in_channels > 3:
            x = torch.cat([x, sparse.to(image.dtype)], 1)
        if self.in_channels == 5:
            x = torch.cat([x, (sparse > 0).to(image.dtype)], 1)
        return x

    def forward_with_right(self, image: Tensor,
                           sparse: Tensor | None) -> tuple[list[Tensor], list[Tensor]]:
        """Left-view outputs (as :meth:`forward`) and the initial right-view disparities.

        Args:
            image: B x 3 x H x W in [0, 1], H and W multiples of 64.
            sparse: B x 1 x H x W disparities in pixels of this width, 0 = no point
                (ignored, and may be None, when ``in_channels`` is 3).

        Returns:
            ``(left, right)``: ``left`` as :meth:`forward` (``initial_scales + 3`` maps);
            ``right`` the right view's ``initial_scales`` initial maps, coarse to fine,
            ``right[i]`` the same scale as ``left[i]``. All B x 1 x H x W in pixels.

        Raises:
            ValueError: a wrong shape, or H or W not a multiple of 64.
        """
        self._check(image, sparse)
        height, width = image.shape[2:]
        conv1, conv2, up_conv12 = self.stem(self._input(image, sparse))
        disps = self.estimation(conv1, conv2, up_conv12)
        refined = self.refinement(conv1, up_conv12, disps)

        def full(disparity: Tensor, level: int) -> Tensor:
            disparity = disparity * 2**level
            if level == 0:
                return disparity
            return F.interpolate(disparity, size=(height, width), mode="bilinear",
                                 align_corners=False)

        initial = [full(disps[level], level) for level in reversed(range(self.initial_scales))]
        left = [d[:, :1] for d in initial]
        left += [full(refined[level], level) for level in reversed(range(REFINED_SCALES))]
        right = [d[:, 1:] for d in initial]
        return left, right

    def final_disparity(self, image: Tensor, sparse: Tensor | None) -> Tensor:
        """The network's output alone, ``forward(image, sparse)[-1]`` (the same values),
        without resizing the maps that only training reads: B x 1 x H x W in pixels."""
        self._check(image, sparse)
        conv1, conv2, up_conv12 = self.stem(self._input(image, sparse))
        disps = self.estimation(conv1, conv2, up_conv12)
        return self.refinement(conv1, up_conv12, disps)[0]

    def forward(self, image: Tensor, sparse: Tensor | None) -> list[Tensor]:
        """Dense left-view disparities from an image and sparse disparities.

        Args:
            image: B x 3 x H x W in [0, 1], H and W multiples of 64 (pad otherwise).
            sparse: B x 1 x H x W disparities in pixels of this width, 0 = no point
                (ignored, and may be None, when ``in_channels`` is 3).

        Returns:
            ``initial_scales + 3`` maps B x 1 x H x W, non-negative, in pixels, coarse to
            fine; the last (refined, full resolution) is the network's output.

        Raises:
            ValueError: a wrong shape, or H or W not a multiple of 64.
        """
        return self.forward_with_right(image, sparse)[0]
