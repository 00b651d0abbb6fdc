"""Pieces shared by the deep stereo backbones: layers, cost volumes, regression, warping.

Conventions: features are ``B x C x H x W``; a disparity ``d`` compares the left pixel ``x``
with the right pixel ``x - d``; positions that fall outside the right view contribute zeros,
as in the authors' code. No volume is built by a Python loop over disparities: the
concatenation volume is a strided view of one padded copy of the right features
(``Tensor.unfold``), and the correlations are blocked matrix products whose band of
disparities is read as a strided view, a bounded chunk of rows at a time.

The layer helpers return ``nn.Sequential`` nests shaped like the original repositories'
helpers (``convbn`` = conv + BN, ``conv2d`` = a one-layer Sequential), so that the parameter
names, and therefore the authors' checkpoints, carry over unchanged.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

#: Elements of one chunk of temporary products in the correlation volumes (64 MiB float32).
CHUNK_ELEMENTS = 1 << 24


# -- layers ---------------------------------------------------------------------------------
def conv_bn(
    in_channels: int, out_channels: int, kernel_size: int, stride: int = 1, padding: int = 0,
    dilation: int = 1,
) -> nn.Sequential:
    """Conv2d (no bias) + BatchNorm2d; a dilated conv pads by its dilation (PSMNet's rule)."""
    return nn.Sequential(
        nn.Conv2d(in_channels, out_channels, kernel_size, stride=stride,
                  padding=dilation if dilation > 1 else padding, dilation=dilation, bias=False),
        nn.BatchNorm2d(out_channels),
    )


def conv_bn_relu(
    in_channels: int, out_channels: int, kernel_size: int, stride: int = 1, padding: int = 0,
    dilation: int = 1,
) -> nn.Sequential:
    """:func:`conv_bn` followed by a ReLU (names ``<i>.0.0`` conv, ``<i>.0.1`` BN)."""
    return nn.Sequential(
        conv_bn(in_channels, out_channels, kernel_size, stride, padding, dilation),
        nn.ReLU(inplace=True),
    )


def _traced() -> bool:
    """Whether the forward pass is being traced or compiled (TorchScript, ONNX, dynamo)."""
    return (torch.jit.is_tracing() or torch.jit.is_scripting() or torch.compiler.is_compiling()
            or torch.onnx.is_in_onnx_export())


class Conv3d(nn.Conv3d):
    """``nn.Conv3d`` that runs oneDNN's kernel on the CPU for a batch of one too.

    PyTorch's choice of CPU kernel sends a float32 batch of one with a 3 x 3 x 3 kernel whose
    first four sizes (N x C x D x H) multiply to at most 20480 to its unvectorised
    ``slow_conv3d``, a rule made for small 2D inputs: PSMNet's eval of one 128 x 384 pair
    with max_disp 64 (the synthetic frames) spent 2.24 s of its 2.75 s there, and takes 0.69 s
    with oneDNN's kernel (one thread; ``benchmarks/steps.py``'s eval row). Batches of two and
    more, and volumes as large as KITTI's, take oneDNN's kernel already. Same parameters and state dict; the results equal
    PyTorch's within float rounding. Traced, scripted, compiled or exported, under autocast,
    on other devices and dtypes, it is ``nn.Conv3d``.
    """

    def _conv_forward(self, input: Tensor, weight: Tensor, bias: Tensor | None) -> Tensor:
        if (input.device.type == "cpu" and input.dim() == 5 and input.size(0) == 1
                and input.dtype == torch.float32 and weight.dtype == torch.float32
                and self.padding_mode == "zeros" and not isinstance(self.padding, str)
                and torch.backends.mkldnn.is_available() and torch.backends.mkldnn.enabled
                and not torch.is_autocast_enabled("cpu") and not _traced()):
            return torch.mkldnn_convolution(input, weight, bias, self.padding, self.stride,
                                            self.dilation, self.groups)
        return super()._conv_forward(input, weight, bias)


def _count_onednn_convolutions() -> None:
    """Teach ``torch.utils.flop_counter`` the FLOPs of ``aten.mkldnn_convolution``, which
    :class:`Conv3d` calls and the counter does not know (it would count those layers as 0):
    those of the same convolution through ``aten.convolution``."""
    from torch.utils import flop_counter

    op = torch.ops.aten.mkldnn_convolution
    if op in flop_counter.flop_registry or op.default in flop_counter.flop_registry:
        return

    @flop_counter.register_flop_formula(op)
    def _flops(x_shape, w_shape, _bias, _padding, _stride, _dilation, _groups, *args,
               out_shape=None, **kwargs) -> int:
        return flop_counter.conv_flop_count(x_shape, w_shape, out_shape, transposed=False)


_count_onednn_convolutions()


def conv_bn_3d(
    in_channels: int, out_channels: int, kernel_size: int, stride: int = 1, padding: int = 0
) -> nn.Sequential:
    """Conv3d (no bias) + BatchNorm3d."""
    return nn.Sequential(
        Conv3d(in_channels, out_channels, kernel_size, stride=stride, padding=padding,
                  bias=False),
        nn.BatchNorm3d(out_channels),
    )


def upconv_bn_3d(in_channels: int, out_channels: int) -> nn.Sequential:
    """ConvTranspose3d 3 x 3 x 3, stride 2 (doubling each size; no bias) + BatchNorm3d: the
    up path of the PSMNet and GwcNet hourglasses."""
    return nn.Sequential(
        nn.ConvTranspose3d(in_channels, out_channels, 3, stride=2, padding=1, output_padding=1,
                           bias=False),
        nn.BatchNorm3d(out_channels),
    )


def conv_bn_relu_3d(
    in_channels: int, out_channels: int, kernel_size: int, stride: int = 1, padding: int = 0
) -> nn.Sequential:
    """:func:`conv_bn_3d` followed by a ReLU."""
    return nn.Sequential(
        conv_bn_3d(in_channels, out_channels, kernel_size, stride, padding),
        nn.ReLU(inplace=True),
    )


def conv(
    in_channels: int, out_channels: int, kernel_size: int, stride: int = 1, padding: int = 0
) -> nn.Sequential:
    """A Conv2d with bias, wrapped in a one-element Sequential (iResNet's ``conv2d``)."""
    return nn.Sequential(
        nn.Conv2d(in_channels, out_channels, kernel_size, stride=stride, padding=padding)
    )


def conv_relu(
    in_channels: int, out_channels: int, kernel_size: int, stride: int = 1, padding: int = 0
) -> nn.Sequential:
    """:func:`conv` followed by a ReLU."""
    return nn.Sequential(
        conv(in_channels, out_channels, kernel_size, stride, padding), nn.ReLU(inplace=True)
    )


# -- input checks ---------------------------------------------------------------------------
def check_stereo_pair(
    left: Tensor, right: Tensor, multiple: int, network: str, minimum: int = 0
) -> None:
    """Check a pair for a backbone: B x 3 x H x W floats, same shape, H and W multiples
    of ``multiple`` and at least ``minimum``.

    Raises:
        ValueError: naming the network, the shapes, and the size it needs.
    """
    for view, image in (("left", left), ("right", right)):
        if image.dim() != 4 or image.shape[1] != 3:
            raise ValueError(
                f"{network}: the {view} image must be B x 3 x H x W, got {tuple(image.shape)}"
            )
        if not image.is_floating_point():
            raise ValueError(f"{network}: the {view} image must be float in [0, 1], "
                             f"got {image.dtype}")
    if left.shape != right.shape:
        raise ValueError(f"{network}: left and right images differ in shape: "
                         f"{tuple(left.shape)} vs {tuple(right.shape)}")
    height, width = left.shape[-2:]
    if height % multiple or width % multiple:
        raise ValueError(
            f"{network} needs H and W that are multiples of {multiple}, got {height} x {width}"
            f"; pad the pair (e.g. to {-(-height // multiple) * multiple} x "
            f"{-(-width // multiple) * multiple}) and crop the prediction back"
        )
    if height < minimum or width < minimum:
        raise ValueError(f"{network} needs H and W of at least {minimum}, got {height} x {width}")


def check_max_disp(max_disp: int, multiple: int, network: str) -> int:
    """``max_disp`` as an int, checked to be a positive multiple of ``multiple``."""
    if int(max_disp) != max_disp or max_disp <= 0 or max_disp % multiple:
        raise ValueError(f"{network} needs max_disp a positive multiple of {multiple}, "
                         f"got {max_disp}")
    return int(max_disp)


def check_loss_weights(
    loss_weights: object, default: tuple[float, ...], network: str
) -> tuple[float, ...]:
    """The per-output loss weights (coarse to fine), one per training output."""
    weights = default if loss_weights is None else tuple(float(w) for w in loss_weights)
    if len(weights) != len(default):
        raise ValueError(f"{network} returns {len(default)} maps in training; got "
                         f"{len(weights)} loss weights {list(weights)}")
    return weights


# -- cost volumes ---------------------------------------------------------------------------
def _right_windows(right: Tensor, d_min: int, d_max: int) -> Tensor:
    """Strided view B x C x H x W x K of the right features at ``x - d``, d = d_max .. d_min.

    Window ``k`` at column ``x`` holds ``right[..., x - (d_max - k)]``, zero outside the image;
    K = d_max - d_min + 1 and ``d_min <= 0 <= d_max``. One padded copy of ``right`` backs the
    view: padded column ``p`` holds ``right[p - d_max]``, and window ``x`` starts at ``p = x``.
    """
    padded = F.pad(right, (d_max, -d_min))
    return padded.unfold(3, d_max - d_min + 1, 1)


def concat_volume(
    left: Tensor, right: Tensor, num_disp: int, out: Tensor | None = None
) -> Tensor:
    """Concatenation cost volume (PSMNet, GwcNet).

    Args:
        left: B x C x H x W left features.
        right: B x C x H x W right features.
        num_disp: D, the number of disparities 0 .. D-1 (in feature pixels).
        out: optional B x 2C x D x H x W tensor to fill (e.g. channels of a larger volume);
            every element is written.

    Returns:
        B x 2C x D x H x W (``out`` when given): ``[:, :C, d, y, x] = left[:, :, y, x]`` and
        ``[:, C:, d, y, x] = right[:, :, y, x - d]`` where ``x >= d``, zeros elsewhere.
    """
    batch, channels, height, width = left.shape
    if out is None:
        out = left.new_empty(batch, 2 * channels, num_disp, height, width)
    x = torch.arange(width, device=left.device)
    d = torch.arange(num_disp, device=left.device)
    inside = (x[None, :] >= d[:, None]).to(left.dtype).view(1, 1, num_disp, 1, width)
    out[:, :channels] = left.unsqueeze(2) * inside
    # Windows run d = D-1 .. 0 (zeros where x < d); flip to 0 .. D-1 and put D before H, W.
    out[:, channels:] = _right_windows(right, 0, num_disp - 1).flip(-1).permute(0, 1, 4, 2, 3)
    return out


def _block_width(width: int, span: int) -> int:
    """The divisor of ``width`` closest to ``span`` (ties to the larger): the column block."""
    divisors = [b for b in range(1, width + 1) if width % b == 0]
    return min(divisors, key=lambda b: (abs(b - span), -b))


def _exporting() -> bool:
    """Whether ``torch.export`` (and so the dynamo ONNX exporter) is tracing the network."""
    check = getattr(torch.compiler, "is_exporting", None)
    return bool(check()) if check is not None else False


def _direct_correlation(
    left: Tensor, right: Tensor, d_min: int, d_max: int, num_groups: int, ascending: bool,
    out: Tensor,
) -> Tensor:
    """:func:`_banded_correlation`'s result as one product over the K-window view of the right
    features: no size-dependent blocking, so an exported graph holds for any width (it holds a
    B x C x H x W x K product at once: the export path only)."""
    batch, channels, height, width = left.shape
    windows = _right_windows(right, d_min, d_max)  # B x C x H x W x K, d = d_max .. d_min
    if ascending:
        windows = windows.flip(-1)
    product = (left.unsqueeze(-1) * windows).view(batch, num_groups, channels // num_groups,
                                                  height, width, -1).mean(2)
    out.copy_(product.permute(0, 1, 4, 2, 3))
    return out


def _banded_correlation(
    left: Tensor, right: Tensor, d_min: int, d_max: int, num_groups: int, ascending: bool,
    out: Tensor, chunk_elements: int,
) -> Tensor:
    """Fill ``out`` (B x G x K x H x W) with group-wise correlations over disparities.

    ``out[:, g, j, y, x]`` is the mean over the channels of group ``g`` of
    ``left[c, y, x] * right[c, y, x - d_j]`` (0 where ``x - d_j`` is outside), with
    ``d_j = d_min + j`` if ``ascending`` else ``d_max - j``; ``d_min <= 0 <= d_max``.

    The columns are cut into blocks of width ``Bw``; one batched matrix product per block
    correlates its ``Bw`` left columns with the ``Bw + K - 1`` right columns they can see,
    and the band of K disparities is read off the product as a strided view. That is about
    (Bw + K - 1) / K times the multiply-adds of the direct sum, but runs as GEMMs instead of
    a K-fold product tensor: several times faster and lighter, forward and backward. Rows
    are done a chunk at a time so that the products hold about ``chunk_elements``.
    """
    if _exporting():
        return _direct_correlation(left, right, d_min, d_max, num_groups, ascending, out)
    batch, channels, height, width = left.shape
    span = d_max - d_min + 1
    per_group = channels // num_groups
    block = _block_width(width, span)
    blocks = width // block
    seen = block + span - 1  # right columns one block of left columns meets
    rows = max(1, chunk_elements // max(1, batch * num_groups * width * seen))
    # The backward of a split is one concatenation (a slice of a shared tensor would
    # allocate a zero gradient of the whole tensor per chunk).
    for y0, (left_rows, right_rows) in zip(range(0, height, rows),
                                           zip(left.split(rows, 2), right.split(rows, 2))):
        h = left_rows.shape[2]
        # B x G x h x blocks x Bw x C/G
        lb = left_rows.view(batch, num_groups, per_group, h, blocks, block).permute(
            0, 1, 3, 4, 5, 2)
        # Padded column p holds right column p - d_max; block n sees p in [n Bw, n Bw + seen).
        padded = F.pad(right_rows, (d_max, -d_min))
        rb = padded.unfold(3, seen, block).view(batch, num_groups, per_group, h, blocks, seen)
        rb = rb.permute(0, 1, 3, 4, 2, 5)  # B x G x h x blocks x C/G x seen
        if ascending:
            rb = rb.flip(-1)  # so that d ascends with the column of the product
        product = torch.matmul(lb, rb).div_(per_group)  # B x G x h x blocks x Bw x seen
        s = product.stride()
        # Left column i of a block meets disparity d at product column i + d_max - d, or
        # (flipped) seen - 1 - i - d_max + d: a band with strides (seen +- 1, 1).
        if ascending:
            band = product.as_strided(
                (batch, num_groups, h, blocks, block, span), (*s[:4], seen - 1, 1),
                product.storage_offset() + seen - 1 - d_max + d_min)
        else:
            band = product.as_strided(
                (batch, num_groups, h, blocks, block, span), (*s[:4], seen + 1, 1),
                product.storage_offset())
        target = out[:, :, :, y0:y0 + h].unflatten(-1, (blocks, block))
        target.copy_(band.permute(0, 1, 5, 2, 3, 4))
    return out


def groupwise_correlation_volume(
    left: Tensor, right: Tensor, num_disp: int, num_groups: int,
    chunk_elements: int = CHUNK_ELEMENTS, out: Tensor | None = None,
) -> Tensor:
    """Group-wise correlation volume (GwcNet).

    The channels are split into ``num_groups`` groups of C / G; each group's entry is the mean
    over its channels of ``left[c, y, x] * right[c, y, x - d]`` (0 where ``x < d``), computed
    as blocked matrix products (see :func:`_banded_correlation`).

    Args:
        left: B x C x H x W left features.
        right: B x C x H x W right features.
        num_disp: D, disparities 0 .. D-1.
        num_groups: G, which must divide C.
        chunk_elements: bound on the elements of one chunk of products.
        out: optional B x G x D x H x W tensor to fill (e.g. channels of a larger volume);
            every element is written.

    Returns:
        B x G x D x H x W (``out`` when given).
    """
    batch, channels, height, width = left.shape
    if channels % num_groups:
        raise ValueError(f"{channels} feature channels do not split into {num_groups} groups")
    if out is None:
        out = left.new_empty(batch, num_groups, num_disp, height, width)
    return _banded_correlation(left, right, 0, num_disp - 1, num_groups, True, out,
                               chunk_elements)


def horizontal_correlation(
    left: Tensor, right: Tensor, radius: int, chunk_elements: int = CHUNK_ELEMENTS
) -> Tensor:
    """1-D correlation along rows (iResNet's correlation layer), zero-padded.

    Args:
        left: B x C x H x W left features.
        right: B x C x H x W right features.
        radius: r; offsets -r .. r.
        chunk_elements: bound on the elements of one chunk of products.

    Returns:
        B x (2r+1) x H x W whose channel ``k`` is the mean over channels of
        ``left[c, y, x] * right[c, y, x + k - r]`` (so channel ``k`` is disparity ``r - k``).
    """
    batch, _, height, width = left.shape
    out = left.new_empty(batch, 1, 2 * radius + 1, height, width)
    return _banded_correlation(left, right, -radius, radius, 1, False, out, chunk_elements)[:, 0]


# -- disparity head -------------------------------------------------------------------------
def disparity_regression(scores: Tensor) -> Tensor:
    """Soft-argmin: the expected disparity under softmax(scores) over 0 .. D-1.

    The networks learn scores (higher = better match); soft-argmin of costs is the same with
    scores = -costs.

    Args:
        scores: B x D x H x W.

    Returns:
        B x 1 x H x W, sum_d d * softmax(scores)_d.
    """
    prob = F.softmax(scores, dim=1)
    values = torch.arange(scores.shape[1], dtype=scores.dtype, device=scores.device)
    return (prob * values.view(1, -1, 1, 1)).sum(1, keepdim=True)


def regress_full_resolution(cost: Tensor, max_disp: int, height: int, width: int) -> Tensor:
    """PSMNet's head: a coarse volume of scores, upsampled, then soft-argmin at full size.

    Args:
        cost: B x 1 x D' x H' x W' scores from the 3-D aggregation (at 1/4 resolution).
        max_disp: disparities 0 .. max_disp - 1 at full resolution.
        height, width: the input size.

    Returns:
        B x 1 x height x width disparities in input pixels.
    """
    # Trilinear with align_corners=True, as both original repositories do.
    full = F.interpolate(cost, size=[max_disp, height, width], mode="trilinear",
                         align_corners=True)
    return disparity_regression(full.squeeze(1))


def upsample_disparity(disparity: Tensor, height: int, width: int) -> Tensor:
    """Bilinear upsampling (align_corners=True) of a map whose values are already in pixels."""
    if disparity.shape[-2:] == (height, width):
        return disparity
    return F.interpolate(disparity, size=[height, width], mode="bilinear", align_corners=True)


# -- warping --------------------------------------------------------------------------------
def image_warp(
    image: Tensor, disparity: Tensor, align_corners: bool = True, padding_mode: str = "zeros"
) -> Tensor:
    """Sample ``image`` at ``(x - disparity, y)`` with ``grid_sample`` (bilinear).

    The sampling positions are normalised as the authors' ``image_warp`` does,
    ``2 * x / (W - 1) - 1``, which is exact for ``align_corners=True``: the output at ``x`` is
    the image at ``x - d``. With ``align_corners=False`` the same normalisation lands on
    ``(x - d) * W / (W - 1) - 0.5`` (and ``y * H / (H - 1) - 0.5``): what that code computes
    on PyTorch >= 1.3, whose default flag changed; the released iResNet weights come from
    PyTorch 1.0.1, i.e. ``True``.

    Args:
        image: B x C x H x W, the view to sample (e.g. the right features).
        disparity: B x 1 x H x W, pixels of the target (left) view.
        align_corners: passed to ``grid_sample``.
        padding_mode: ``grid_sample``'s padding mode (zeros outside the image by default).

    Returns:
        B x C x H x W.
    """
    batch, _, height, width = image.shape
    if height < 2 or width < 2:
        raise ValueError(f"warping needs H, W >= 2, got {height} x {width}")
    xs = torch.arange(width, dtype=image.dtype, device=image.device).view(1, 1, width)
    ys = torch.arange(height, dtype=image.dtype, device=image.device).view(1, height, 1)
    gx = (xs - disparity[:, 0]) * (2.0 / (width - 1)) - 1.0
    gy = (ys * (2.0 / (height - 1)) - 1.0).expand_as(gx)
    grid = torch.stack((gx, gy), dim=-1)
    return F.grid_sample(image, grid, mode="bilinear", padding_mode=padding_mode,
                         align_corners=align_corners)


def init_msra_(module: nn.Module) -> None:
    """The initialisation of PSMNet, GwcNet and iResNet: N(0, 2 / (k^2 * out)) convolutions.

    Plain (not transposed) Conv2d/Conv3d weights get the normal draw and zero bias; batch
    norms get weight 1, bias 0; transposed convolutions keep PyTorch's default, as there.
    """
    for m in module.modules():
        if type(m) in (nn.Conv2d, nn.Conv3d, Conv3d):
            fan_out = m.out_channels
            for k in m.kernel_size:
                fan_out *= k
            nn.init.normal_(m.weight, 0.0, (2.0 / fan_out) ** 0.5)
            if m.bias is not None:
                nn.init.zeros_(m.bias)
        elif isinstance(m, nn.modules.batchnorm._BatchNorm):
            nn.init.ones_(m.weight)
            nn.init.zeros_(m.bias)
