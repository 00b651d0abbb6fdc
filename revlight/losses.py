"""Training losses: proxy regression (berHu, smooth L1), image reconstruction, smoothness.

Conventions: disparities are ``B x 1 x H x W`` in pixels of the left view, images
``B x 3 x H x W`` in [0, 1]; a target pixel is valid where it is ``> 0`` and finite. Every
loss returns a scalar that is 0 (and still part of the graph, so ``backward`` works) when no
pixel is valid: a frame without proxies gives no gradient and no NaN.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor

from revlight import native as native_kernels
from revlight.registry import Contract

#: The contract of the ``loss`` kind, checked on every loss the registry builds.
CONTRACT = Contract(
    "loss(outputs: list of B x 1 x H x W, target B x 1 x H x W, batch) -> scalar tensor.",
    callable,
    "a callable",
)

__all__ = ["PhotoLoss", "ProxyLoss", "SequenceLoss", "berhu", "edge_aware_smoothness", "edge_aware_smoothness_raw",
           "photometric", "reconstruction_error", "ssim", "sample_along_rows", "weighted_smooth_l1"]


def _valid(target: Tensor) -> Tensor:
    return torch.isfinite(target) & (target > 0)


def _zero(pred: Tensor) -> Tensor:
    # A zero that keeps the graph: backward works and gives zero gradients.
    return pred.sum() * 0.0


#: Where berHu's ``c`` takes its maximum error: every pixel (the authors' code) or the valid ones.
BERHU_MAX = ("all", "valid")


class _NativeLoss(torch.autograd.Function):
    """A loss of one map computed with its gradient by a :mod:`revlight.native` kernel
    (``kernel(pred, *rest) -> (value, grad)``), the gradient kept for backward."""

    @staticmethod
    def forward(ctx: Any, kernel: Any, pred: Tensor, *rest: Any) -> Tensor:
        value, grad = kernel(pred, *rest)
        ctx.save_for_backward(grad)
        return value

    @staticmethod
    def backward(ctx: Any, upstream: Tensor) -> tuple[Tensor | None, ...]:
        (grad,) = ctx.saved_tensors
        return (None, upstream * grad, *([None] * (len(ctx.needs_input_grad) - 2)))


def _native_map(native: bool | str, pred: Tensor, *others: Tensor) -> bool:
    """Whether a float32 CPU map that needs a gradient, and its images or targets that need
    none, go to a native loss kernel."""
    return (native is not False and torch.is_grad_enabled() and pred.requires_grad
            and pred.dim() == 4 and pred.shape[1] == 1
            and all(o.dtype == torch.float32 and not o.requires_grad for o in others)
            and pred.dtype == torch.float32 and native_kernels.use(native, pred, *others))


def berhu(pred: Tensor, target: Tensor, valid: Tensor | None = None, c_ratio: float = 0.2,
          c_over: str = "valid", native: bool | str = "auto") -> Tensor:
    """The reverse Huber loss over valid pixels, with ``c = c_ratio * max |error|`` over the batch.

    ``|e|`` where ``|e| <= c``, ``(e^2 + c^2) / (2c)`` beyond (Laina et al. 2016; the MCN proxy
    loss of the authors' code uses ``c_ratio = 0.2``).

    Args:
        pred, target: B x 1 x H x W disparities.
        valid: bool mask of the pixels to count (default: where the target is valid).
        c_over: ``"valid"``: the maximum is over the valid pixels' errors; ``"all"``: over the
            whole batch, a pixel without a target counting as a target of 0 (its error is
            ``|pred|``), as the authors' code computes it (its proxies are 0 there).

        native: whether a float32 CPU prediction that needs a gradient (without ``valid``)
            is computed, with its gradient, by :mod:`revlight.native`'s kernel in one pass
            ("auto": where it compiles; the same numbers up to float rounding), or by the
            torch code here (false).

    Returns:
        Scalar: the mean over valid pixels, 0 when there are none.
    """
    if c_over not in BERHU_MAX:
        raise ValueError(f"c_over must be one of {', '.join(BERHU_MAX)}, got {c_over!r}")
    if (valid is None and target.shape == pred.shape and _native_map(native, pred, target)):
        return _NativeLoss.apply(native_kernels.berhu, pred, target.detach(), c_ratio,
                                 c_over == "all")
    valid = _valid(target) if valid is None else valid & _valid(target)
    if not bool(valid.any()):
        return _zero(pred)
    err = (pred - target)[valid].abs()
    # c is a constant of the step (no gradient through the max), as in the original.
    if c_over == "all":
        largest = (pred - torch.where(valid, target, 0.0)).abs().max().detach()
    else:
        largest = err.max().detach()
    c = (c_ratio * largest).clamp_min(1e-6)
    quad = (err * err + c * c) / (2 * c)
    return torch.where(err <= c, err, quad).mean()


def weighted_smooth_l1(outputs: Sequence[Tensor], target: Tensor, weights: Sequence[float],
                       beta: float = 1.0) -> Tensor:
    """Mean over outputs of ``w_i * smooth L1(output_i, target)`` on valid target pixels.

    Args:
        outputs: disparities B x 1 x H x W (the backbone's list, coarse to fine).
        target: B x 1 x H x W proxy disparity, 0 = none.
        weights: one weight per output.

    Returns:
        Scalar; 0 (with zero gradients) when no pixel of the batch is valid.
    """
    if len(outputs) != len(weights):
        raise ValueError(f"{len(outputs)} outputs but {len(weights)} loss weights")
    valid = _valid(target)
    if not bool(valid.any()):
        return sum(_zero(o) for o in outputs)
    terms = [w * F.smooth_l1_loss(o[valid], target[valid], beta=beta)
             for o, w in zip(outputs, weights)]
    return sum(terms) / len(terms)


def sample_along_rows(source: Tensor, disparity: Tensor, sign: float = -1.0,
                    align_corners: bool = True) -> Tensor:
    """Sample ``source`` at ``x + sign * disparity`` along each row (bilinear, zeros outside).

    With ``sign = -1`` the right image warped by the left disparity reconstructs the left
    image (left x matches right x - d); ``sign = +1`` the other way.

    Args:
        source: B x C x H x W.
        disparity: B x 1 x H x W, pixels.
        align_corners: pixel centres at -1 and 1 (True) or pixel edges (False), as
            ``grid_sample`` defines them; the sampled positions are pixel-exact either way.

    Returns:
        B x C x H x W.
    """
    b, _, h, w = source.shape
    xs = torch.arange(w, device=source.device, dtype=source.dtype).view(1, 1, w)
    ys = torch.arange(h, device=source.device, dtype=source.dtype).view(1, h, 1)
    x = xs + sign * disparity[:, 0]
    if align_corners:
        gx, gy = 2 * x / max(w - 1, 1) - 1, (2 * ys / max(h - 1, 1) - 1).expand(b, h, w)
    else:
        gx, gy = (2 * x + 1) / w - 1, ((2 * ys + 1) / h - 1).expand(b, h, w)
    grid = torch.stack((gx, gy), dim=-1)
    return F.grid_sample(source, grid, mode="bilinear", padding_mode="zeros",
                         align_corners=align_corners)


def _box3(a: Tensor) -> Tensor:
    """Mean over 3 x 3 windows without padding (B x C x H x W -> B x C x H-2 x W-2): two
    shifted-slice sums, separable, cheaper on the CPU than ``avg_pool2d`` forward and back."""
    a = a[..., :-2, :] + a[..., 1:-1, :] + a[..., 2:, :]
    return (a[..., :-2] + a[..., 1:-1] + a[..., 2:]) * (1.0 / 9.0)


_SSIM_C1, _SSIM_C2 = 0.01 ** 2, 0.03 ** 2


def _ssim_terms(x: Tensor, y: Tensor) -> tuple[Tensor, ...]:
    """The padded images, the means and the four factors of SSIM (see :func:`ssim`)."""
    x, y = F.pad(x, (1, 1, 1, 1), mode="reflect"), F.pad(y, (1, 1, 1, 1), mode="reflect")
    mu_x, mu_y, xx, yy, xy = _box3(torch.cat((x, y, x * x, y * y, x * y), 1)).chunk(5, 1)
    mu_xy = mu_x * mu_y
    mu_x2, mu_y2 = mu_x * mu_x, mu_y * mu_y
    a1, a2 = 2 * mu_xy + _SSIM_C1, 2 * (xy - mu_xy) + _SSIM_C2
    b1, b2 = mu_x2 + mu_y2 + _SSIM_C1, (xx - mu_x2) + (yy - mu_y2) + _SSIM_C2
    return x, y, mu_x, mu_y, a1, a2, b1, b2


class _SSIMOfSecond(torch.autograd.Function):
    """SSIM with its gradient for ``y`` alone, written out: the image a loss compares with
    (``x``) takes no gradient, and three box filters of the upstream gradient replace the
    backward pass of every step of the forward one (half its time on the CPU)."""

    @staticmethod
    def forward(ctx: Any, x: Tensor, y: Tensor) -> Tensor:
        xp, yp, mu_x, mu_y, a1, a2, b1, b2 = _ssim_terms(x, y)
        value = (a1 * a2) / (b1 * b2)
        ctx.save_for_backward(y, xp, yp, mu_x, mu_y, a1, a2, b1, b2, value)
        return value.clamp(-1, 1)

    @staticmethod
    def backward(ctx: Any, grad: Tensor) -> tuple[None, Tensor]:
        y, xp, yp, mu_x, mu_y, a1, a2, b1, b2, value = ctx.saved_tensors
        grad = torch.where((value >= -1) & (value <= 1), grad, 0.0)  # clamp's gradient
        den = b1 * b2
        # d value / d (mu_y, E[y^2], E[xy]) at each output pixel
        g_mu = grad * (2 * mu_x * (a2 - a1) / den - 2 * mu_y * value * (1 / b1 - 1 / b2))
        g_yy = -grad * value / b2
        g_xy = grad * 2 * a1 / den
        # the box filter's adjoint: each padded pixel gets 1/9 of the 3 x 3 outputs around it
        box_mu, box_yy, box_xy = _box3(F.pad(torch.cat((g_mu, g_yy, g_xy), 1),
                                             (2, 2, 2, 2))).chunk(3, 1)
        grad_padded = box_mu + 2 * yp * box_yy + xp * box_xy
        return None, torch.ops.aten.reflection_pad2d_backward(grad_padded, y, [1, 1, 1, 1])


def ssim(x: Tensor, y: Tensor) -> Tensor:
    """Structural similarity per pixel over 3 x 3 windows (reflection padded), B x C x H x W.

    The five window statistics are filtered in one pass over their channel stack. Where only
    ``y`` needs a gradient (a reconstruction against a fixed image), the gradient is the
    written-out one of :class:`_SSIMOfSecond`, equal to autograd's up to float rounding."""
    if y.requires_grad and not x.requires_grad and torch.is_grad_enabled():
        return _SSIMOfSecond.apply(x, y)
    _, _, _, _, a1, a2, b1, b2 = _ssim_terms(x, y)
    return ((a1 * a2) / (b1 * b2)).clamp(-1, 1)


def reconstruction_error(target: Tensor, reconstructed: Tensor, alpha: float = 0.85) -> Tensor:
    """Per-pixel ``alpha (1 - SSIM) / 2 + (1 - alpha) L1``, averaged over channels: B x 1 x H x W."""
    dssim = (1 - ssim(target, reconstructed)) / 2
    l1 = (target - reconstructed).abs()
    return (alpha * dssim + (1 - alpha) * l1).mean(1, keepdim=True)


def photometric(target: Tensor, source: Tensor, disparity: Tensor, sign: Tensor | float = -1.0,
                alpha: float = 0.85, native: bool | str = "auto") -> Tensor:
    """Mean reconstruction error of ``target`` from ``source`` warped by ``disparity``.

    Args:
        target, source: B x 3 x H x W images.
        disparity: B x 1 x H x W, the target view's disparity.
        sign: -1 to sample the source at x - d (left target, right source), +1 for x + d; a
            B-tensor gives one sign per sample (mirrored pairs swap the direction).
        native: whether float32 CPU inputs whose images need no gradient (a training loss)
            are computed, with the disparity's gradient, by :mod:`revlight.native`'s kernel
            in one pass over each image's rows ("auto": where it compiles; the same numbers
            up to float rounding), or by the torch code here (false).
    """
    if (target.dim() == 4 and target.shape == source.shape and min(target.shape[2:]) >= 2
            and disparity.shape == (target.shape[0], 1, *target.shape[2:])
            and _native_map(native, disparity, target, source)):
        signs = (sign.to(disparity).reshape(-1).expand(target.shape[0])
                 if isinstance(sign, Tensor) else disparity.new_full((target.shape[0],),
                                                                     float(sign)))
        return _NativeLoss.apply(native_kernels.photometric, disparity, target, source,
                                 signs.detach(), alpha)
    if isinstance(sign, Tensor):
        shift = sign.to(disparity).view(-1, 1, 1, 1) * disparity
    else:
        shift = float(sign) * disparity
    reconstructed = sample_along_rows(source, shift, sign=1.0)
    return reconstruction_error(target, reconstructed, alpha).mean()


def edge_aware_smoothness(disparity: Tensor, image: Tensor) -> Tensor:
    """Edge-aware first-order smoothness of the mean-normalised disparity (monodepth2).

    ``|dx d*| exp(-|dx I|) + |dy d*| exp(-|dy I|)``, with ``d* = d / mean(d)`` per image and
    image gradients averaged over channels.
    """
    d = disparity / (disparity.mean((2, 3), keepdim=True) + 1e-7)
    dx_d = (d[..., :, 1:] - d[..., :, :-1]).abs()
    dy_d = (d[..., 1:, :] - d[..., :-1, :]).abs()
    dx_i = (image[..., :, 1:] - image[..., :, :-1]).abs().mean(1, keepdim=True)
    dy_i = (image[..., 1:, :] - image[..., :-1, :]).abs().mean(1, keepdim=True)
    return (dx_d * torch.exp(-dx_i)).mean() + (dy_d * torch.exp(-dy_i)).mean()


def edge_aware_smoothness_raw(disparity: Tensor, image: Tensor,
                              native: bool | str = "auto") -> Tensor:
    """The authors' MCN smoothness: ``mean |dx d * exp(-|dx I|) + dy d * exp(-|dy I|)|``.

    On the disparities in pixels as they are (no normalisation), with monodepth's gradients
    ``d(x) - d(x + 1)`` (0 in the last column and row) and image gradients averaged over
    channels; the two weighted gradients are added before the absolute value, as the code
    does. ``native``: as :func:`berhu`'s (for a B x 1 x H x W float32 disparity that needs a
    gradient and an image that needs none).
    """
    if (image.dim() == 4 and image.shape[0] == disparity.shape[0]
            and image.shape[2:] == disparity.shape[2:] and _native_map(native, disparity, image)):
        return _NativeLoss.apply(native_kernels.smoothness_raw, disparity,
                                 _remembered_weights(image))
    wx, wy = _smoothness_weights(image)
    return (_gx(disparity) * wx + _gy(disparity) * wy).abs().mean()


def _gx(t: Tensor) -> Tensor:
    return F.pad(t[..., :, :-1] - t[..., :, 1:], (0, 1))


def _gy(t: Tensor) -> Tensor:
    return F.pad(t[..., :-1, :] - t[..., 1:, :], (0, 0, 0, 1))


#: The last image whose smoothness weights were computed: (image, its version, weights).
#: The image is held, so that no other tensor takes its memory while it is remembered.
_last_weights: list[tuple[Tensor, int, tuple[Tensor, Tensor]]] = []


def _smoothness_weights(image: Tensor) -> tuple[Tensor, Tensor]:
    """``exp(-mean_c |gx(image)|)`` and the same of gy, B x 1 x H x W."""
    return (torch.exp(-_gx(image).abs().mean(1, keepdim=True)),
            torch.exp(-_gy(image).abs().mean(1, keepdim=True)))


def _remembered_weights(image: Tensor) -> tuple[Tensor, Tensor]:
    """:func:`_smoothness_weights` of an image that needs no gradient, remembered for the
    next call while the image is unchanged (a training step's maps share their image)."""
    if image.is_inference():  # no version counter to tell a change by
        return _smoothness_weights(image.detach())
    last = _last_weights[0] if _last_weights else None
    if last is not None and last[0] is image and last[1] == image._version:
        return last[2]
    with torch.no_grad():
        weights = _smoothness_weights(image)
    _last_weights[:] = [(image, image._version, weights)]
    return weights


class ProxyLoss:
    """``loss=proxy``: the weighted multi-scale smooth L1 on valid proxy pixels.

    Args:
        weights: one weight per backbone output, coarse to fine (None: the backbone's
            ``loss_weights``, set by the training module).
        beta: smooth L1's transition point (1, as in the authors' code).
        max_disp_mask: also leave out the proxies at or beyond the network's ``max_disp``
            (``max_disp``, set by the training module from the backbone), which a network
            whose output stops there cannot reach (PSMNet's original training does it on
            ground truth); false, the authors' proxy training, counts them.
    """

    def __init__(self, weights: Sequence[float] | None = None, beta: float = 1.0,
                 max_disp_mask: bool = False) -> None:
        self.weights = None if weights is None else [float(w) for w in weights]
        self.beta = float(beta)
        self.max_disp_mask = bool(max_disp_mask)
        self.max_disp: float | None = None

    def __call__(self, outputs: Sequence[Tensor], target: Tensor, batch: dict | None = None) -> Tensor:
        weights = self.weights if self.weights is not None else [1.0] * len(outputs)
        if self.max_disp_mask and self.max_disp:
            target = torch.where(target < self.max_disp, target, torch.zeros_like(target))
        return weighted_smooth_l1(outputs, target, weights, self.beta)


class SequenceLoss(ProxyLoss):
    """``loss=sequence``: RAFT-Stereo's sequence loss (the official ``train_stereo.py``) on
    valid proxy pixels: ``sum_i w_i * mean |d_i - proxy|`` over the updates, first to last,
    ``w_i`` the backbone's ``loss_weights`` (RAFT-Stereo's: gamma 0.9 adjusted to the count,
    the last update 1; :func:`revlight.backbones.raftstereo.sequence_weights`); a proxy pixel
    counts where it is valid and under ``max_value`` (the official 700 px).

    Args:
        weights: one weight per output (None: the backbone's ``loss_weights``).
        max_value: proxies at or above it are left out.
        max_disp_mask: also leave out those at or beyond the network's ``max_disp``.
        beta: smooth L1's transition point in place of the L1 (0, the official: the L1).
    """

    def __init__(self, weights: Sequence[float] | None = None, max_value: float = 700.0,
                 max_disp_mask: bool = False, beta: float = 0.0) -> None:
        super().__init__(weights, beta, max_disp_mask)
        self.max_value = float(max_value)

    def __call__(self, outputs: Sequence[Tensor], target: Tensor, batch: dict | None = None) -> Tensor:
        weights = self.weights if self.weights is not None else [1.0] * len(outputs)
        if len(outputs) != len(weights):
            raise ValueError(f"{len(outputs)} outputs but {len(weights)} loss weights")
        valid = _valid(target) & (target < self.max_value)
        if self.max_disp_mask and self.max_disp:
            valid &= target < self.max_disp
        if not bool(valid.any()):
            return sum(_zero(o) for o in outputs)
        return sum(w * F.smooth_l1_loss(o[valid], target[valid], beta=self.beta)  # beta 0: L1
                   for o, w in zip(outputs, weights))


class PhotoLoss:
    """``loss=photo``: self-supervision by image reconstruction, the PHOTO baseline.

    Per output: ``alpha (1 - SSIM) / 2 + (1 - alpha) L1`` between the left image and the right
    image warped by the predicted disparity, plus ``smooth_weight`` times the edge-aware
    smoothness of the mean-normalised disparity (monodepth2's choices: alpha 0.85, 1e-3);
    averaged over the outputs. It ignores the proxy target.
    """

    def __init__(self, alpha: float = 0.85, smooth_weight: float = 1e-3) -> None:
        self.alpha, self.smooth_weight = float(alpha), float(smooth_weight)

    def __call__(self, outputs: Sequence[Tensor], target: Tensor | None, batch: dict) -> Tensor:
        left, right = batch["left"], batch["right"]
        terms = [photometric(left, right, d, -1.0, self.alpha)
                 + self.smooth_weight * edge_aware_smoothness(d, left) for d in outputs]
        return sum(terms) / len(terms)
