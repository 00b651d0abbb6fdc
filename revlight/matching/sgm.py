"""Semi-global matching (SGM, Hirschmueller, TPAMI 2008) on census Hamming costs.

Per-pixel cost C: the 5 x 5 census Hamming distance (0..24), optionally summed over a small
box. Along each scanline direction r the cost is aggregated as

    L_r(p, d) = C(p, d) + min(L_r(p-r, d), L_r(p-r, d-1) + P1, L_r(p-r, d+1) + P1,
                              min_k L_r(p-r, k) + P2) - min_k L_r(p-r, k)

(a path starts at the image border with L_r = C), and the volume the matcher returns is the
sum over the 4 (horizontal, vertical) or 8 (and diagonal) directions. Winner-take-all on that
volume gives both views; sub-pixel parabola fits and a 3 x 3 median follow when enabled.

Defaults ``p1=8, p2=48``: census costs are Hamming distances of 24 bits, where a correct
match costs a few bits (noise, sampling) and a wrong one on texture about half of them
(~12). P1 = 8, less than one mismatched pixel, lets a path follow a slanted surface; P2 = 48,
about four mismatched pixels, makes a jump pay off only where a few pixels along the path
agree on it, as at a depth edge, yet keeps objects a dozen pixels wide. libSGM's defaults,
P1 = 10 and P2 = 120 for 9 x 7 census codes of 31 (centre-symmetric) or 63 bits, scale to
P1 = 4..8 and P2 = 45..93 for 24 bits. On the synthetic KITTI-like scenes of ``data=synth``
(3 frames of 768 x 256, 8 paths) P2 = 48 is the best of 16..128: non-occluded bad-3 30.7%
against 33.6% (P2 = 32), 31.2% (64) and 33.9% (96), with P1 from 4 to 10 within 0.5%. With
``block`` > 1 the costs grow about block**2-fold, and P1 and P2 should grow with them.

``adaptive_p2``: P2 at pixel p on path r becomes ``max(P1, P2 / (255 |I(p) - I(p-r)| + 1))``
with I the left grey image in [0, 1], so intensity edges, where depth edges tend to be, make
jumps cheaper (Hirschmueller's P2 / |I(p) - I(p-r)|, with + 1 against division by zero).

Layout and memory: the aggregation runs on B x H x W x (D+1) tensors (candidates innermost),
so every recursion step, horizontal or vertical, reads and writes whole contiguous cost rows.
It holds the pixel-cost volume, the running sum and one row or column of path state; the
returned volume is the sum itself as a B x (D+1) x H x W view in channels-last layout
(``cost.permute(0, 2, 3, 1)`` is contiguous). Impossible candidates (x - d < 0) carry a large
finite cost inside the recursion (no inf - inf) and are +inf in the returned volume.

``native`` (default ``"auto"``): for CPU tensors the work runs in :mod:`revlight.native`'s C
kernels where they compile. The aggregation is two passes over the volume, a forward one
carrying the directions that come from above or the left and a backward one the others, on
two threads at once; with ``block=1`` the pixel costs are computed inside the passes, so no
pixel-cost volume is stored (the returned sum is the only volume). Winner-take-all, the
sub-pixel fit and the median run in C as well. The numbers are the torch code's: the same
float32 operations in the same order per direction, so with integer penalties (the
defaults) the volume and the disparities are bit for bit those of ``native=false``; with
``adaptive_p2`` or non-integer penalties the 8 directions' sums are added in another order
(relative differences of about 1e-7). CUDA tensors and ``native=false`` run the torch code.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor

from revlight import native as native_kernels
from revlight.matching.base import (
    CHUNK_ELEMENTS,
    Matcher,
    Matching,
    check_pair,
    fast_winner_take_all,
)
from revlight.matching.census import (
    CensusCosts,
    census_bits,
    census_transform,
    check_block,
    check_census_window,
    to_grey,
)

#: Scanline directions (dy, dx): the path runs from p - r to p.
DIRECTIONS = {
    4: ((0, 1), (0, -1), (1, 0), (-1, 0)),
    8: ((0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1)),
}


class SGM(Matcher):
    """Semi-global matching on census costs.

    Args:
        max_disp: the largest candidate disparity.
        paths: scanline directions, 8 (with diagonals) or 4 (horizontal and vertical).
        p1: penalty of a 1 px disparity change between neighbours along a path.
        p2: penalty of a larger change (>= p1).
        census_window: census window side (3 or 5).
        block: side of the box the per-pixel Hamming costs are summed over (odd; 1: none).
        subpixel: refine both views' disparities by a parabola through the costs at d-1, d,
            d+1.
        median: 3 x 3 median filter of the valid disparities of both views.
        adaptive_p2: shrink P2 with the left image's intensity change along the path.
        native: whether the pixel costs (``block=1``), the aggregation, the winner-take-all,
            the sub-pixel fit and the median of CPU tensors run in :mod:`revlight.native`'s
            C kernels (the same numbers, bit for bit with integer penalties; several times
            faster): ``"auto"`` (where they compile), true or false (the torch code, also
            the one for CUDA tensors).
    """

    def __init__(
        self,
        max_disp: int = 192,
        paths: int = 8,
        p1: float = 8.0,
        p2: float = 48.0,
        census_window: int = 5,
        block: int = 1,
        subpixel: bool = True,
        median: bool = True,
        adaptive_p2: bool = False,
        native: bool | str = "auto",
    ) -> None:
        super().__init__(max_disp)
        if isinstance(paths, bool) or paths not in DIRECTIONS:
            raise ValueError(f"paths must be 4 or 8, got {paths!r}")
        for name, value in (("p1", p1), ("p2", p2)):
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                math.isfinite(value) and value >= 0
            ):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if p2 < p1:
            raise ValueError(f"p2 must be >= p1, got p1={p1!r}, p2={p2!r}")
        self.paths = paths
        self.p1 = float(p1)
        self.p2 = float(p2)
        self.census_window = check_census_window(census_window)
        self.block = check_block(block)
        self.subpixel = bool(subpixel)
        self.median = bool(median)
        self.adaptive_p2 = bool(adaptive_p2)
        self.native = native_kernels.check_native(native)
        # The native volume's memory, kept from frame to frame (see native.Buffers).
        self._volumes = native_kernels.Buffers()

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(max_disp={self.max_disp}, paths={self.paths}, p1={self.p1}, "
            f"p2={self.p2}, census_window={self.census_window}, block={self.block}, "
            f"subpixel={self.subpixel}, median={self.median}, adaptive_p2={self.adaptive_p2}, "
            f"native={self.native!r})"
        )

    def cost_volume(self, left: Tensor, right: Tensor) -> Tensor:
        """The summed aggregated costs B x (max_disp+1) x H x W float32 (channels-last view).

        +inf where x - d < 0; every other entry is finite.
        """
        check_pair(left, right)
        grey_left = to_grey(left)
        left_census = census_transform(grey_left, self.census_window)
        right_census = census_transform(to_grey(right), self.census_window)
        # Above anything a possible candidate reaches on one path (<= C + P2), with margin.
        impossible = 4.0 * (census_bits(self.census_window) * self.block**2 + 2 * self.p2) + 1024
        grey = grey_left[:, 0].to(torch.float32) if self.adaptive_p2 else None
        if self.block == 1 and native_kernels.use(self.native, left_census):
            # The kernel computes the pixel costs where it needs them: no volume of them.
            total = native_kernels.sgm_census_aggregate(
                left_census, right_census, self.max_disp + 1, impossible, self.paths,
                self.p1, self.p2, grey, mask=True, buffers=self._volumes)
            return total.permute(0, 3, 1, 2)
        pixel = pixel_costs(left_census, right_census, self.max_disp, self.block, impossible)
        total = aggregate(pixel, self.paths, self.p1, self.p2, grey, native=self.native,
                          mask_impossible=True)
        del pixel
        return total.permute(0, 3, 1, 2)

    def __call__(self, left: Tensor, right: Tensor) -> Matching:
        """Match a pair: WTA of the summed volume, then sub-pixel and median when enabled.

        The WTA is the shared one's (:func:`~revlight.matching.base.winner_take_all`, read
        off the volume without a gather); disparity 0 stays 0 (invalid) through both steps.
        """
        cost = self.cost_volume(left, right)
        if native_kernels.use(self.native, cost):
            disparity, disparity_right = native_kernels.winner_take_all_last(cost)
        else:
            matching = fast_winner_take_all(cost)
            disparity, disparity_right = matching.disparity, matching.disparity_right
        if self.subpixel:
            disparity = subpixel_refine(cost, disparity, "left", self.native)
            disparity_right = subpixel_refine(cost, disparity_right, "right", self.native)
        if self.median:
            disparity = median3x3_valid(disparity, self.native)
            disparity_right = median3x3_valid(disparity_right, self.native)
        return Matching(disparity=disparity, disparity_right=disparity_right, cost=cost)


def pixel_costs(
    left_census: Tensor,
    right_census: Tensor,
    max_disp: int,
    block: int = 1,
    impossible: float = 1e6,
    chunk_elements: int = CHUNK_ELEMENTS,
) -> Tensor:
    """Census costs in the aggregation layout B x H x W x (D+1), impossible ones finite.

    Planes of candidates are computed a group at a time into a B x k x H x W buffer of
    about ``chunk_elements`` and transposed into place: each pixel receives k consecutive
    candidates at once, which keeps the transposition cache-friendly.

    Args:
        left_census, right_census: B x 1 x H x W int32 census codes.
        max_disp: the largest candidate D.
        block: odd box side, as in :func:`~revlight.matching.census.census_cost_volume`.
        impossible: the finite cost given to candidates with x - d < 0.
        chunk_elements: bound on the elements of the group buffer.

    Returns:
        B x H x W x (D+1) float32, contiguous.
    """
    costs = CensusCosts(left_census, right_census, block)
    batch, _, height, width = costs.shape
    ncand = max_disp + 1
    device = left_census.device
    out = torch.empty(batch, height, width, ncand, dtype=torch.float32, device=device)
    group = max(1, min(ncand, chunk_elements // max(1, batch * height * width)))
    buffer = torch.empty(batch, group, height, width, dtype=torch.float32, device=device)
    for d0 in range(0, ncand, group):
        d1 = min(ncand, d0 + group)
        planes = buffer[:, :d1 - d0]
        for d in range(d0, d1):
            costs.plane(d, out=planes[:, d - d0:d - d0 + 1])
        out[..., d0:d1] = planes.clamp_(max=impossible).permute(0, 2, 3, 1)
    return out


def aggregate(
    cost: Tensor, paths: int = 8, p1: float = 8.0, p2: float = 48.0, grey: Tensor | None = None,
    native: bool | str = "auto", mask_impossible: bool = False,
) -> Tensor:
    """Sum over scanline directions of the SGM path costs L_r (module docstring).

    Args:
        cost: B x H x W x N float32 pixel costs, all finite (candidates innermost).
        paths: 4 or 8 directions.
        p1, p2: penalties of 1 px and larger disparity changes.
        grey: B x H x W grey image in [0, 1] of the left view for the adaptive P2, or None
            for a constant P2.
        native: ``"auto"``, true or false: CPU tensors in :mod:`revlight.native`'s kernel
            (:func:`revlight.native.sgm_aggregate`: two passes over the volume, the same
            recursion in the same float32 operations; only the order in which the
            directions are added up differs), else the torch loop below.
        mask_impossible: set the sums of the candidates d > x, impossible in the left view,
            to +inf (after the aggregation, in which they took part with their finite cost).

    Returns:
        B x H x W x N float32, the sum of L_r over the directions.
    """
    if cost.dim() != 4:
        raise ValueError(f"aggregate needs costs B x H x W x N, got {tuple(cost.shape)}")
    if isinstance(paths, bool) or paths not in DIRECTIONS:
        raise ValueError(f"paths must be 4 or 8, got {paths!r}")
    tensors = (cost,) if grey is None else (cost, grey)
    if cost.dtype == torch.float32 and native_kernels.use(native, *tensors):
        return native_kernels.sgm_aggregate(cost, paths, float(p1), float(p2), grey,
                                             mask=mask_impossible)
    total = torch.zeros_like(cost)
    for dy, dx in DIRECTIONS[paths]:
        if dy == 0:
            # A horizontal path steps along x; its state is a column of rows x candidates.
            _scan(cost.transpose(1, 2), total.transpose(1, 2), p1, p2,
                  None if grey is None else grey.transpose(1, 2), reverse=dx < 0, shift=0)
        else:
            _scan(cost, total, p1, p2, grey, reverse=dy < 0, shift=dx)
    if mask_impossible:
        width, ncand = cost.shape[-2:]
        x = torch.arange(width, device=cost.device)
        d = torch.arange(ncand, device=cost.device)
        total.masked_fill_((d[None, :] > x[:, None]).view(1, 1, width, ncand), torch.inf)
    return total


def _scan(
    cost: Tensor, total: Tensor, p1: float, p2: float, grey: Tensor | None, reverse: bool,
    shift: int,
) -> None:
    """Add one direction's L_r to ``total``, stepping along dim 1 of B x A x X x N views.

    The predecessor of (a, x) is (a - 1, x - shift), or (a + 1, x - shift) when reversed;
    one outside the image is a zero state, which makes L_r = C there (a path start). The
    state keeps L_r - min_k L_r of the previous step, so the recursion's ``- min_k`` is
    already done and ``min_k + P2`` is P2 itself.
    """
    batch, steps, across, ncand = cost.shape
    device = cost.device
    # State: the previous step's L_r - min_k L_r with a zero column each side (path starts)
    # and +inf at candidates -1 and N (no neighbour there).
    state = torch.zeros(batch, across + 2, ncand + 2, dtype=torch.float32, device=device)
    state[..., 0] = torch.inf
    state[..., -1] = torch.inf
    inner = state[:, 1:across + 1, 1:ncand + 1]
    pred = state[:, 1 - shift:1 - shift + across]  # the predecessors of this step's pixels
    pred_cost = pred[..., 1:ncand + 1]
    step = torch.empty(batch, across, ncand, dtype=torch.float32, device=device)
    low = torch.empty(batch, across, 1, dtype=torch.float32, device=device)
    if grey is not None:
        grey_state = torch.zeros(batch, across + 2, dtype=torch.float32, device=device)
        grey_pred = grey_state[:, 1 - shift:1 - shift + across]
    order = range(steps - 1, -1, -1) if reverse else range(steps)
    for a in order:
        torch.minimum(pred[..., :ncand], pred[..., 2:], out=step)
        step += p1
        torch.minimum(step, pred_cost, out=step)
        if grey is None:
            step.clamp_(max=p2)
        else:
            here = grey[:, a]
            jump = p2 / ((here - grey_pred).abs_() * 255.0 + 1.0)
            torch.minimum(step, jump.clamp_(min=p1).unsqueeze(-1), out=step)
            grey_state[:, 1:across + 1] = here
        step += cost[:, a]  # now L_r(p, .)
        total[:, a] += step
        torch.amin(step, dim=-1, keepdim=True, out=low)
        torch.sub(step, low, out=inner)


def _cost_at(cost: Tensor, candidate: Tensor, column: Tensor) -> Tensor:
    """cost[b, candidate, y, column] for index maps B x 1 x H x W (+inf where out of range)."""
    batch, ncand, height, width = cost.shape
    inside = (candidate >= 0) & (candidate < ncand) & (column >= 0) & (column < width)
    b = torch.arange(batch, device=cost.device).view(-1, 1, 1, 1)
    y = torch.arange(height, device=cost.device).view(1, 1, -1, 1)
    values = cost[b, candidate.clamp(0, ncand - 1), y, column.clamp(0, width - 1)]
    return values.masked_fill_(~inside, torch.inf)


def subpixel_refine(cost: Tensor, disparity: Tensor, view: str = "left",
                    native: bool | str = "auto") -> Tensor:
    """Parabola fit through the costs at d-1, d, d+1 of each pixel's integer disparity.

    ``d + (c(d-1) - c(d+1)) / (2 (c(d-1) - 2 c(d) + c(d+1)))``, clamped to d +- 0.5, where
    both neighbours are finite and the parabola opens upwards; other pixels, and d = 0
    (invalid), keep their value.

    Args:
        cost: B x (D+1) x H x W volume (lower = better).
        disparity: B x 1 x H x W integer-valued WTA disparities of ``view``.
        view: ``"left"`` (candidate d of left x is cost[d, x]) or ``"right"`` (right x
            matches left x + d: cost[d, x + d]).
        native: ``"auto"``, true or false: float32 CPU volumes in
            :func:`revlight.native.subpixel_refine` (the same float32 operations), else the
            torch code.

    Returns:
        B x 1 x H x W float32.
    """
    if view not in ("left", "right"):
        raise ValueError(f"view must be 'left' or 'right', got {view!r}")
    if cost.dtype == torch.float32 and native_kernels.use(native, cost, disparity):
        return native_kernels.subpixel_refine(cost, disparity, view == "right")
    d = disparity.round().long()
    x = torch.arange(cost.shape[-1], device=cost.device).view(1, 1, 1, -1)
    costs = []
    for k in (-1, 0, 1):
        candidate = d + k
        costs.append(_cost_at(cost, candidate, x + candidate if view == "right" else x))
    below, centre, above = costs
    curvature = below - 2 * centre + above
    fit = torch.isfinite(below) & torch.isfinite(above) & (curvature > 0) & (d > 0)
    offset = (below - above) / (2 * torch.where(fit, curvature, 1.0))
    offset = torch.where(fit, offset.clamp(-0.5, 0.5), 0.0)
    return disparity.to(torch.float32) + offset


def median3x3_valid(disparity: Tensor, native: bool | str = "auto") -> Tensor:
    """3 x 3 median of the valid (> 0) values around each valid pixel; invalid stay 0.

    Out-of-image and invalid neighbours take no part; with an even number of valid values
    the lower middle one is taken (torch's median), so integer maps stay integer.

    Args:
        disparity: B x 1 x H x W float.
        native: ``"auto"``, true or false: CPU maps in
            :func:`revlight.native.median3x3_valid`, else the torch code.

    Returns:
        B x 1 x H x W float32.
    """
    if native_kernels.use(native, disparity):
        return native_kernels.median3x3_valid(disparity)
    height, width = disparity.shape[-2:]
    valid = disparity > 0
    values = F.pad(disparity.to(torch.float32).masked_fill(~valid, torch.nan), (1, 1, 1, 1),
                   value=torch.nan)
    windows = torch.cat(
        [values[:, :, dy:dy + height, dx:dx + width] for dy in range(3) for dx in range(3)],
        dim=1,
    )
    median = windows.nanmedian(dim=1, keepdim=True).values
    return torch.where(valid, median, 0.0)
