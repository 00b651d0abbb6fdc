"""The confidence measures of WILD (Tosi et al., "Learning confidence measures in the wild",
BMVC 2017), one public function each.

Every measure returns a float map B x 1 x H x W where higher means more confident; the binary
ones (LRC, UC, MED) return 0/1. Inputs follow the matcher contract: cost volumes
B x (D+1) x H x W with lower = better and +inf for impossible candidates, candidate d
comparing left x with right x - d; disparities B x 1 x H x W, 0 = invalid. A NaN cost reads
as +inf where c1 is read, and a cost curve holding NaN gets peak ratio 0.

Conventions shared by the measures:

- c1 is the cost of the pixel's own disparity, read at candidate round(d1) (clamped to
  0..D); with a winner-take-all disparity that is the minimum of the cost curve.
- Window measures (MED, DA, DS, APKR) use square windows of odd side, centred on the pixel,
  with valid-only borders: only in-image pixels count, and shares are taken over the number
  of in-image pixels of the window. Invalid disparities (0) count as the value 0: the
  measures describe the disparity map as it is, and WILD drops d1 = 0 at the end anyway.
- Nothing here loops over pixels or disparities: window statistics loop over the window's
  offsets (whole-image operations), the cost volume is read in row chunks of bounded size.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator

import torch
import torch.nn.functional as F
from torch import Tensor

from revlight import native as native_kernels
from revlight.filters.lrc import left_right_check
from revlight.matching.base import CHUNK_ELEMENTS

#: The constants of the peak ratio (c2m + eps) / (c1 + eps) and of DSM's numerator/denominator.
PKR_EPS = 0.01
DSM_EPS = 0.001

#: Bits used per int64 word by the distinct-value counting of DS (62 keeps words positive).
_BITS = 62

#: Elements of one chunk of the cost volume that second_minimum scans at a time (about 24 MiB
#: of temporaries; larger chunks are no faster).
SCAN_CHUNK = CHUNK_ELEMENTS // 4

#: What second_minimum adds to the costs that are not local minima.
_NOT_A_MINIMUM = 3e38


# -- input checks and shared pieces -----------------------------------------------------------
def _check_disparity(disp: Tensor, name: str = "disparity") -> None:
    if not isinstance(disp, Tensor) or disp.dim() != 4 or disp.shape[1] != 1:
        shape = tuple(disp.shape) if isinstance(disp, Tensor) else type(disp).__name__
        raise ValueError(f"{name} must be B x 1 x H x W, got {shape}")


def _check_cost(cost: Tensor, disp: Tensor) -> None:
    _check_disparity(disp)
    if not isinstance(cost, Tensor) or cost.dim() != 4:
        shape = tuple(cost.shape) if isinstance(cost, Tensor) else type(cost).__name__
        raise ValueError(f"a cost volume is B x (D+1) x H x W, got {shape}")
    if cost.shape[0] != disp.shape[0] or cost.shape[2:] != disp.shape[2:]:
        raise ValueError(
            f"cost volume {tuple(cost.shape)} and disparity {tuple(disp.shape)} differ in "
            "batch or image size"
        )


def _check_window(window: int, name: str = "window") -> None:
    if isinstance(window, bool) or not isinstance(window, int) or window < 1 or window % 2 == 0:
        raise ValueError(f"{name} must be an odd positive integer, got {window!r}")


def _candidate(disp: Tensor, ncand: int) -> Tensor:
    """The candidate index of each disparity: round(d) clamped to 0..ncand-1 (long)."""
    return torch.round(disp).long().clamp_(0, ncand - 1)


def _target(disp: Tensor) -> Tensor:
    """The right-view column x - round(d) each left pixel matches (long, not clamped)."""
    width = disp.shape[3]
    x = torch.arange(width, device=disp.device).view(1, 1, 1, width)
    return x - torch.round(disp).long()


def matched_cost(cost: Tensor, disp: Tensor) -> Tensor:
    """c1: the cost of each pixel's disparity, ``cost[round(d)]`` (NaN read as +inf).

    Args:
        cost: B x (D+1) x H x W.
        disp: B x 1 x H x W.

    Returns:
        B x 1 x H x W float32.
    """
    _check_cost(cost, disp)
    c1 = cost.gather(1, _candidate(disp, cost.shape[1])).to(torch.float32)
    return torch.where(torch.isnan(c1), torch.inf, c1)


def window_count(
    height: int, width: int, window: int, device: torch.device | str = "cpu"
) -> Tensor:
    """Number of in-image pixels of the window centred on each pixel: 1 x 1 x H x W float32."""
    r = window // 2

    def along(n: int) -> Tensor:
        i = torch.arange(n, device=device)
        return ((i + r).clamp(max=n - 1) - (i - r).clamp(min=0) + 1).to(torch.float32)

    return (along(height)[:, None] * along(width)[None, :]).view(1, 1, height, width)


def window_sum(values: Tensor, window: int) -> Tensor:
    """Sum over the window centred on each pixel, with valid-only borders rescaled.

    Away from the borders this is the plain sum of the ``window x window`` values. Near a
    border it is the mean of the window's in-image values times ``window**2``, so a border
    pixel is not ranked lower only because part of its window lies outside the image.
    (Separable average pools that leave the padding out of the count.)

    Args:
        values: B x C x H x W float.
        window: odd side of the window.

    Returns:
        B x C x H x W float32.
    """
    _check_window(window)
    if window == 1:
        return values.to(torch.float32)
    r = window // 2
    mean = F.avg_pool2d(values.to(torch.float32), (1, window), stride=1, padding=(0, r),
                        count_include_pad=False)
    mean = F.avg_pool2d(mean, (window, 1), stride=1, padding=(r, 0), count_include_pad=False)
    return mean * float(window * window)


def _neighbours(disp: Tensor, window: int, replicate: bool = False) -> Iterator[Tensor]:
    """Each offset's shifted copy of ``disp`` over the window (views; NaN outside the image,
    or the nearest border value with ``replicate``)."""
    height, width = disp.shape[2:]
    padded = _padded(disp, window, replicate)
    for dy in range(window):
        for dx in range(window):
            yield padded[:, :, dy:dy + height, dx:dx + width]


def _padded(disp: Tensor, window: int, replicate: bool = False) -> Tensor:
    """``disp`` float32 padded by ``window // 2``: NaN outside (or the border replicated)."""
    r = window // 2
    if replicate:
        return F.pad(disp.to(torch.float32), (r, r, r, r), mode="replicate")
    return F.pad(disp.to(torch.float32), (r, r, r, r), value=math.nan)


def _counter(disp: Tensor, window: int) -> Tensor:
    """A zeroed per-pixel counter wide enough for ``window**2`` (uint8 when it fits)."""
    dtype = torch.uint8 if window * window < 256 else torch.int32
    return torch.zeros(disp.shape, dtype=dtype, device=disp.device)


# -- the measures -----------------------------------------------------------------------------
def lrc(
    disp_l: Tensor, disp_r: Tensor, tolerance: float = 1.0, require_valid: bool = True
) -> Tensor:
    """LRC, binary: 1 where ``|d_L(x) - d_R(x - round(d_L(x)))| <= tolerance``.

    See :func:`revlight.filters.lrc.left_right_check`: matches outside the image fail, and
    so, with ``require_valid``, do invalid disparities (0) on either side. Without it, as in
    the BMVC 2017 program, a 0 is a disparity like any other (a right 0 then confirms a left
    1).

    Returns:
        B x 1 x H x W float32 of 0/1.
    """
    return left_right_check(disp_l, disp_r, tolerance, require_valid).to(torch.float32)


def uniqueness(cost: Tensor, disp_l: Tensor, ties: str = "all") -> Tensor:
    """UC, binary: the uniqueness constraint.

    The left pixels of a row that map to the same right pixel x - round(d1) compete; the
    ones with the lowest c1 keep the flag (a scatter-amin of c1 onto the target columns,
    then a comparison). Pixels with a non-finite c1 or a target outside the image take no
    part and get 0.

    Args:
        cost: B x (D+1) x H x W.
        disp_l: B x 1 x H x W left disparities.
        ties: ``"all"``: every pixel whose c1 equals the lowest one keeps the flag (none of
            them is beaten by a strictly better match), and pixels with an invalid disparity
            (<= 0) take no part. ``"first"``: as the BMVC 2017 program's left-to-right scan,
            only the leftmost of the tied pixels keeps it, and pixels at d1 = 0 compete too.

    Returns:
        B x 1 x H x W float32 of 0/1.
    """
    _check_ties(ties)
    c1 = matched_cost(cost, disp_l)
    width = disp_l.shape[3]
    target = _target(disp_l)
    valid = torch.isfinite(c1) & (target >= 0) & (target < width)
    if ties == "all":
        valid &= disp_l > 0
    key = torch.where(valid, c1, torch.inf)
    target = target.clamp_(0, width - 1)
    best = torch.full_like(key, torch.inf).scatter_reduce_(3, target, key, "amin")
    keep = valid & (key <= best.gather(3, target))
    if ties == "first":
        x = torch.arange(width, device=disp_l.device).expand_as(target)
        column = torch.where(keep, x, width)
        first = torch.full_like(column, width).scatter_reduce_(3, target, column, "amin")
        keep &= x == first.gather(3, target)
    return keep.to(torch.float32)


#: How ties are broken in WILD: every tied pixel, or the first in raster order (the program).
TIES = ("all", "first")


def _check_ties(ties: str) -> None:
    if ties not in TIES:
        raise ValueError(f"ties must be one of {', '.join(TIES)}, got {ties!r}")


def median_consistency(
    disp_l: Tensor, window: int = 11, tolerance: float = 1.0, border: str = "valid",
    native: bool | str = "auto",
) -> Tensor:
    """MED, binary: 1 where ``|d1 - median of d1 over the window| <= tolerance``.

    Computed without sorting: the median lies in [d1 - t, d1 + t] exactly when at least
    rank window values are <= d1 + t and fewer than rank are < d1 - t.

    Args:
        disp_l: B x 1 x H x W.
        window: odd side of the window (the paper's 11).
        tolerance: pixels.
        border: ``"valid"``: the median is over the window's in-image pixels; with an even
            count (only at borders) it is the lower median, the value of rank ceil(n / 2), as
            ``torch.median``. ``"replicate"``: as the BMVC 2017 program's OpenCV
            ``medianBlur``: the map is first saturated to 8 bits (0..255), and the window is
            filled out by replicating the border, so every median is of ``window**2`` values.
        native: whether CPU maps are counted by :mod:`revlight.native`'s C kernel (the same
            counts): "auto", true or false.

    Returns:
        B x 1 x H x W float32 of 0/1.
    """
    _check_disparity(disp_l)
    _check_window(window)
    if border not in ("valid", "replicate"):
        raise ValueError(f"border must be 'valid' or 'replicate', got {border!r}")
    d = disp_l.to(torch.float32)
    if border == "replicate":
        d = torch.round(d).clamp_(0, 255)
    upper, lower = d + tolerance, d - tolerance
    if native_kernels.use(native, d):
        at_most, below = native_kernels.median_counts(
            _padded(d, window, border == "replicate"), upper, lower, window)
    else:
        at_most, below = _counter(d, window), _counter(d, window)
        for shifted in _neighbours(d, window, replicate=border == "replicate"):
            at_most += shifted <= upper
            below += shifted < lower
    if border == "replicate":
        rank = torch.tensor((window * window + 1) // 2, device=d.device)
    else:
        n = window_count(d.shape[2], d.shape[3], window, d.device)
        rank = torch.div(n + 1, 2, rounding_mode="floor")
    return ((at_most >= rank) & (below < rank)).to(torch.float32)


def disparity_agreement(disp_l: Tensor, window: int = 11, native: bool | str = "auto"
                        ) -> Tensor:
    """DA: share of the window's in-image pixels whose d1 differs from the centre's by < 1.

    The centre itself counts (so the share is in (0, 1]).

    Args:
        disp_l: B x 1 x H x W.
        window: odd side of the window (the paper's 11).
        native: whether CPU maps are counted by :mod:`revlight.native`'s C kernel (the same
            counts): "auto", true or false.

    Returns:
        B x 1 x H x W float32 in (0, 1].
    """
    _check_disparity(disp_l)
    _check_window(window)
    d = disp_l.to(torch.float32)
    lower, upper = d - 1.0, d + 1.0
    if native_kernels.use(native, d):
        agree = native_kernels.count_between(_padded(d, window), lower, upper, window)
    else:
        agree = _counter(d, window)
        for shifted in _neighbours(d, window):
            agree += (shifted > lower) & (shifted < upper)
    return agree.to(torch.float32) / window_count(d.shape[2], d.shape[3], window, d.device)


def disparity_scattering(disp_l: Tensor, window: int = 11, native: bool | str = "auto"
                         ) -> Tensor:
    """DS: ``-log(number of distinct d1 values in the window / in-image pixels of the window)``.

    Disparities are rounded to integers (negative ones to 0) before counting. Counting is by
    bit sets: each pixel holds one bit for its value (62 values per int64 word), the window
    OR of the bit sets (separable, by doubling) holds the values present, and a popcount
    gives the number of distinct ones. Memory: ceil((max d1 + 1) / 62) int64 maps.

    Args:
        disp_l: B x 1 x H x W.
        window: odd side of the window (the paper's 11).
        native: whether CPU maps are counted by :mod:`revlight.native`'s C kernel (a window
            sliding along each row, the same counts): "auto", true or false.

    Returns:
        B x 1 x H x W float32, <= 0 (0 when the window holds one value only).
    """
    _check_disparity(disp_l)
    _check_window(window)
    height, width = disp_l.shape[2:]
    value = torch.round(disp_l).long().clamp_(min=0)
    n = window_count(height, width, window, disp_l.device)
    if native_kernels.use(native, disp_l):
        return -torch.log(native_kernels.distinct(value, window).to(torch.float32) / n)
    words = int(value.max()) // _BITS + 1 if value.numel() else 1
    word, bit = torch.div(value, _BITS, rounding_mode="floor"), value % _BITS
    sets = torch.zeros((words, *disp_l.shape), dtype=torch.int64, device=disp_l.device)
    sets.scatter_(0, word.unsqueeze(0), torch.bitwise_left_shift(torch.ones_like(bit), bit)[None])
    sets = _or_window(_or_window(sets, 4, window), 3, window)
    distinct = _popcount(sets).sum(0).to(torch.float32)
    return -torch.log(distinct / n)


def _or_window(sets: Tensor, dim: int, window: int) -> Tensor:
    """Bitwise OR over a centred window along ``dim`` (zeros outside), by doubling."""
    if window == 1:
        return sets
    r, size = window // 2, sets.shape[dim]
    zeros = sets.new_zeros((*sets.shape[:dim], r, *sets.shape[dim + 1:]))
    run = torch.cat([zeros, sets, zeros], dim)  # run[i] = OR of padded[i .. i + length - 1]
    length = 1
    while 2 * length <= window:
        n = run.shape[dim] - length
        run = run.narrow(dim, 0, n) | run.narrow(dim, length, n)
        length *= 2
    return run.narrow(dim, 0, size) | run.narrow(dim, window - length, size)


def _popcount(x: Tensor) -> Tensor:
    """Number of set bits of non-negative int64 values (SWAR, no multiplication)."""
    x = x - ((x >> 1) & 0x5555555555555555)
    x = (x & 0x3333333333333333) + ((x >> 2) & 0x3333333333333333)
    x = (x + (x >> 4)) & 0x0F0F0F0F0F0F0F0F
    x = x + (x >> 8)
    x = x + (x >> 16)
    x = x + (x >> 32)
    return x & 0x7F


def second_minimum(cost: Tensor, disp: Tensor, chunk_elements: int = SCAN_CHUNK) -> Tensor:
    """c2m: the cost at the second local minimum of each pixel's cost curve.

    Candidate d is a local minimum of the curve c(0..D) when ``c(d) < c(d-1)`` and
    ``c(d) <= c(d+1)``, with c(-1) = c(D+1) = +inf: strict on the left and loose on the
    right, so a flat valley counts once, at its first candidate (the one winner-take-all
    picks). +inf candidates are never minima. c2m is the lowest local minimum other than the
    pixel's own candidate round(d1). When the curve has no other local minimum (a single
    valley, or very few finite candidates near the left border), c2m falls back to the
    largest finite cost of the curve (a single valley is confident; a curve with one finite
    candidate gets c2m = c1); with no finite cost at all it is -inf. A curve holding NaN
    gives NaN. Costs are assumed non-negative and below 3e38.

    The volume is read in row chunks of about ``chunk_elements`` candidates.

    Args:
        cost: B x (D+1) x H x W, lower = better.
        disp: B x 1 x H x W, the disparities d1 whose candidate is excluded.
        chunk_elements: bound on the elements of one chunk's temporaries.

    Returns:
        B x 1 x H x W float32.
    """
    out = torch.empty(disp.shape, dtype=torch.float32, device=cost.device)
    for y0, y1, curve, value in _other_minima(cost, disp, False, chunk_elements):
        c2m = value.amin(1, keepdim=True)
        none = c2m[:, 0] >= _NOT_A_MINIMUM  # B x h x W: no second local minimum
        if bool(none.any()):
            curves = curve.permute(0, 2, 3, 1)[none]  # K x (D+1), only the pixels concerned
            c2m[:, 0][none] = torch.where(torch.isfinite(curves), curves, -torch.inf).amax(1)
        out[:, :, y0:y1] = c2m
    return out


def _other_minima(cost: Tensor, disp: Tensor, strict: bool, chunk_elements: int):
    """Row chunks of the cost curves with every candidate that is not a local minimum, or is
    the pixel's own round(d1), raised by 3e38 (+inf stays +inf).

    Local minimum: ``c(d) < c(d-1)`` and ``c(d) <= c(d+1)`` with c(-1) = c(D+1) = +inf
    (``strict=False``, :func:`second_minimum`), or below both neighbours, the one neighbour
    only at d = 0 and d = D (``strict=True``, the program's). Yields
    ``(y0, y1, curve, penalised)``, B x (D+1) x (y1 - y0) x W each, in buffers reused by the
    next chunk; the chunks hold about ``chunk_elements`` candidates.
    """
    _check_cost(cost, disp)
    batch, ncand, height, width = cost.shape
    own = _candidate(disp, ncand)
    rows = max(1, min(height, chunk_elements // max(1, batch * ncand * width)))
    shape = (batch, ncand, rows, width)
    minimum = torch.empty(shape, dtype=torch.bool, device=cost.device)
    second = torch.empty(shape, dtype=torch.bool, device=cost.device)
    penalised = torch.empty(shape, dtype=torch.float32, device=cost.device)
    for y0 in range(0, height, rows):
        y1 = min(height, y0 + rows)
        curve = cost[:, :, y0:y1].to(torch.float32)
        flag, other, value = (t[:, :, :y1 - y0] for t in (minimum, second, penalised))
        torch.lt(curve[:, 1:], curve[:, :-1], out=flag[:, 1:])
        if strict:
            flag[:, 0] = True
            torch.lt(curve[:, :-1], curve[:, 1:], out=other[:, :-1])
        else:
            torch.lt(curve[:, 0], torch.inf, out=flag[:, 0])
            torch.le(curve[:, :-1], curve[:, 1:], out=other[:, :-1])
        flag[:, :-1] &= other[:, :-1]
        flag.scatter_(1, own[:, :, y0:y1], False)
        # Costs that are not minima get +3e38 (inf stays inf): one vectorised pass, where
        # torch.where / masked_fill are several times slower on CPU.
        torch.logical_not(flag, out=value)
        torch.add(curve, value, alpha=_NOT_A_MINIMUM, out=value)
        yield y0, y1, curve, value


def peak_ratio(cost: Tensor, disp: Tensor) -> Tensor:
    """PKR: ``(c2m + 0.01) / (c1 + 0.01)`` per pixel (0 where c1 is not finite).

    c1 and c2m as in :func:`matched_cost` and :func:`second_minimum`. Costs are assumed
    non-negative (as census Hamming distances are).

    Returns:
        B x 1 x H x W float32.
    """
    c1 = matched_cost(cost, disp)
    c2m = second_minimum(cost, disp)
    ratio = (c2m + PKR_EPS) / (c1 + PKR_EPS)
    return torch.where(torch.isfinite(c1) & torch.isfinite(c2m), ratio, 0.0)


def second_minimum_index(
    cost: Tensor, disp: Tensor, chunk_elements: int = SCAN_CHUNK, native: bool | str = "auto",
) -> Tensor:
    """The candidate of the second local minimum of each cost curve, as the BMVC 2017 program.

    Candidate d is a local minimum when its cost is strictly below both neighbours' (only
    the one neighbour at d = 0 and d = D). The second one is the lowest local minimum other
    than the pixel's own candidate round(d1), the first such candidate among equal costs;
    a curve with none gets candidate 0 (the program's unsigned index, set to -1, saturates
    to 0). The volume is read in row chunks of about ``chunk_elements`` candidates.

    Args:
        cost: B x (D+1) x H x W, lower = better.
        disp: B x 1 x H x W, the disparities d1 whose candidate is excluded.
        chunk_elements: bound on the elements of one chunk's temporaries.
        native: whether a float32 volume on the CPU is scanned by :mod:`revlight.native`'s
            C kernel (one pass, the same indices): "auto", true or false.

    Returns:
        B x 1 x H x W long.
    """
    if cost.dtype == torch.float32 and native_kernels.use(native, cost, disp):
        _check_cost(cost, disp)
        return native_kernels.second_minimum_index(cost, _candidate(disp, cost.shape[1]))
    out = torch.zeros(disp.shape, dtype=torch.long, device=cost.device)
    for y0, y1, _, value in _other_minima(cost, disp, True, chunk_elements):
        best, index = value.min(dim=1, keepdim=True)  # the first of equal minima
        out[:, :, y0:y1] = torch.where(best < _NOT_A_MINIMUM, index, 0)
    return out


def apkr(
    cost: Tensor, disp_l: Tensor, window: int = 25, mode: str = "own",
    compile: bool | str = "auto", native: bool | str = "auto",
) -> Tensor:
    """APKR: peak ratios (c2m + 0.01) / (c1 + 0.01) summed over the window around each pixel.

    Args:
        cost: B x (D+1) x H x W, lower = better.
        disp_l: B x 1 x H x W.
        window: odd side of the window (the paper's 25; 1 gives the plain peak ratio).
        mode: ``"own"``: each window pixel's own ratio (its c1 at its d1, c2m of its curve's
            second local minimum, :func:`peak_ratio`), box-summed by :func:`window_sum`
            (plain sum inside the image, in-image mean times ``window**2`` at the borders):
            Kim et al.'s average peak ratio times the window area. ``"authors"``: as the
            BMVC 2017 program: the costs of every in-image window pixel read at the centre
            pixel's candidates, c1's round(d1) and :func:`second_minimum_index`, their
            ratios summed (see :func:`apkr_at_centre`).
        compile: ``"authors"`` mode: whether to compile its window loop (see
            :func:`apkr_at_centre`).
        native: ``"authors"`` mode: whether its scan and window sums run in the C kernels
            (see :func:`apkr_at_centre`).

    Returns:
        B x 1 x H x W float32.
    """
    _check_window(window)
    if mode == "authors":
        return apkr_at_centre(cost, _candidate(disp_l, cost.shape[1]),
                              second_minimum_index(cost, disp_l, native=native), window,
                              compile=compile, native=native)
    if mode != "own":
        raise ValueError(f"mode must be 'own' or 'authors', got {mode!r}")
    return window_sum(peak_ratio(cost, disp_l), window)


#: Elements of one chunk of gathered costs in :func:`apkr_at_centre` (16 MiB of float32).
APKR_CHUNK = 1 << 22

#: Elements of one padded slab of the volume the compiled APKR kernel reads (128 MiB).
APKR_SLAB = 1 << 25

#: ``compile="auto"`` compiles APKR's window loop for images of at least this many pixels
#: (KITTI's 1242 x 375 has 465,750), where the one-off compilation pays for itself.
APKR_COMPILE_PIXELS = 1 << 17

_compiled_kernel = None
_compile_failed = False


def apkr_at_centre(
    cost: Tensor, c1_index: Tensor, c2m_index: Tensor, window: int = 25,
    chunk_elements: int = APKR_CHUNK, compile: bool | str = "auto",
    native: bool | str = "auto",
) -> Tensor:
    """The program's APKR: sum over the window's in-image pixels q of
    ``(cost[c2m_index(p), q] + 0.01) / (cost[c1_index(p), q] + 0.01)``, for each pixel p.

    The sum is then divided by ``window**2`` and multiplied back in float32, as the program
    writes it. Out-of-image cells are read as cost 0 at both candidates, a ratio of exactly
    1, and subtracted at the end.

    Two ways to compute the same sums (equal up to float rounding, which only the order of
    additions changes): eager, for each row offset of the window, each pixel's run of
    ``window`` costs along the row is copied out of an overlapping strided view of a padded
    slab of the volume (one ``index_select`` per offset and candidate map), rows in chunks
    of about ``chunk_elements`` gathered costs; compiled (``torch.compile``), one fused loop
    over the window per pixel, about three times faster at KITTI's size, after a one-off
    compilation of seconds (cached on disk by torch). If compiling fails, a warning says so
    and the eager way is used.

    Args:
        cost: B x (D+1) x H x W.
        c1_index, c2m_index: B x 1 x H x W long candidates in 0..D.
        window: odd side of the window (the program's 25).
        chunk_elements: bound on the elements gathered at once (eager).
        compile: True, False, or ``"auto"``: compiled for images of at least
            :data:`APKR_COMPILE_PIXELS` pixels.
        native: True, False, or ``"auto"``: a float32 volume on the CPU is summed by
            :mod:`revlight.native`'s C kernel (one loop over each window's in-image pixels,
            several times faster than the compiled loop; then ``compile`` plays no part).

    Returns:
        B x 1 x H x W float32.
    """
    _check_window(window)
    if compile not in (True, False, "auto"):
        raise ValueError(f"compile must be true, false or 'auto', got {compile!r}")
    batch, ncand, height, width = cost.shape
    area = float(window * window)
    if (cost.dtype == torch.float32 and window <= native_kernels.MAX_APKR_WINDOW
            and native_kernels.use(native, cost, c1_index, c2m_index)):
        sums = native_kernels.apkr_window_sums(cost, c1_index, c2m_index, window, PKR_EPS)
        return sums / area * area
    if compile == "auto":
        compile = height * width >= APKR_COMPILE_PIXELS
    out = None
    if compile and not _compile_failed:
        out = _apkr_compiled(cost, c1_index, c2m_index, window)
    if out is None:
        out = _apkr_eager(cost, c1_index, c2m_index, window, chunk_elements)
    inside = window_count(height, width, window, cost.device)
    out -= window * window - inside  # the out-of-image ratios of exactly 1
    return out / area * area


def _slab(cost: Tensor, b: int, y0: int, y1: int, r: int) -> Tensor:
    """Rows y0 - r .. y1 + r of image b's volume, zero outside the image: (D+1) x h x w."""
    height = cost.shape[2]
    s0, s1 = max(0, y0 - r), min(height, y1 + r)
    return F.pad(cost[b, :, s0:s1].to(torch.float32), (r, r, r - (y0 - s0), r - (s1 - y1)))


def _apkr_eager(cost, c1_index, c2m_index, window, chunk_elements):
    batch, ncand, height, width = cost.shape
    r = window // 2
    slab_w = width + 2 * r
    out = torch.empty(c1_index.shape, dtype=torch.float32, device=cost.device)
    rows = max(1, min(height, chunk_elements // max(1, width * window)))
    x = torch.arange(width, device=cost.device).view(1, width)  # each run's first column
    for b in range(batch):
        for y0 in range(0, height, rows):
            y1 = min(height, y0 + rows)
            slab = _slab(cost, b, y0, y1, r)
            slab_h = slab.shape[1]
            flat = F.pad(slab.reshape(-1), (0, window))  # room for the last run
            runs = flat.as_strided((ncand * slab_h * slab_w, window), (1, 1))
            total = torch.zeros(y1 - y0, width, dtype=torch.float32, device=cost.device)
            c1 = c1_index[b, 0, y0:y1] * (slab_h * slab_w)
            c2 = c2m_index[b, 0, y0:y1] * (slab_h * slab_w)
            for dy in range(window):
                line = (torch.arange(y1 - y0, device=cost.device) + dy).view(-1, 1)
                base = line * slab_w + x
                num = runs.index_select(0, (c2 + base).reshape(-1))
                den = runs.index_select(0, (c1 + base).reshape(-1))
                num += PKR_EPS
                den += PKR_EPS
                total += (num / den).view(y1 - y0, width, window).sum(2)
            out[b, 0, y0:y1] = total
    return out


def _apkr_window_sums(slab: Tensor, c1: Tensor, c2: Tensor, window: int) -> Tensor:
    """Sum over the window of (slab[c2, q] + eps) / (slab[c1, q] + eps): h x w, for the
    h x w pixels whose windows the slab (D+1) x (h + 2r) x (w + 2r) holds."""
    h, w = c1.shape
    device = slab.device
    steps = torch.arange(window, device=device)
    ys = torch.arange(h, device=device).view(h, 1, 1, 1) + steps.view(1, 1, window, 1)
    xs = torch.arange(w, device=device).view(1, w, 1, 1) + steps.view(1, 1, 1, window)
    num = slab[c2.view(h, w, 1, 1), ys, xs]
    den = slab[c1.view(h, w, 1, 1), ys, xs]
    return ((num + PKR_EPS) / (den + PKR_EPS)).sum((2, 3))


def _apkr_compiled(cost, c1_index, c2m_index, window):
    """The window sums by the compiled kernel, or None (after a warning) if it fails."""
    global _compiled_kernel, _compile_failed
    batch, ncand, height, width = cost.shape
    r = window // 2
    rows = max(1, min(height, APKR_SLAB // max(1, ncand * (width + 2 * r)) - 2 * r))
    out = torch.empty(c1_index.shape, dtype=torch.float32, device=cost.device)
    try:
        if _compiled_kernel is None:
            _compiled_kernel = torch.compile(_apkr_window_sums, dynamic=True)
        for b in range(batch):
            for y0 in range(0, height, rows):
                y1 = min(height, y0 + rows)
                out[b, 0, y0:y1] = _compiled_kernel(
                    _slab(cost, b, y0, y1, r), c1_index[b, 0, y0:y1], c2m_index[b, 0, y0:y1],
                    window)
    except Exception as error:  # a missing compiler, an unsupported device: stay eager
        _compile_failed = True
        warnings.warn(f"APKR runs eagerly: torch.compile failed ({type(error).__name__}: "
                      f"{error})", RuntimeWarning, stacklevel=3)
        return None
    return out


def dsm(
    cost: Tensor, disp_l: Tensor, ds_left: Tensor, ds_right: Tensor, index: str = "exact"
) -> Tensor:
    """DSM, distinctive similarity: ``(DS_L(x) * DS_R(x - d1) + 0.001) / (c1**2 + 0.001)``.

    With ``index="exact"`` DS_R is read at the right column x - round(d1), clamped into the
    image. With ``index="uchar"`` it is read where the BMVC 2017 program reads it: the column
    is held in an unsigned 8-bit variable, so it is ``(x - d1) mod 256``, and a column past
    the row's end reads on into the next rows (clamped to the image's last pixel). Pixels
    whose c1 is not finite get 0, and so does any NaN.

    Args:
        cost: B x (D+1) x H x W.
        disp_l: B x 1 x H x W.
        ds_left: B x 1 x H x W, the left image's self-matching minima (the lowest cost of
            matching it against itself over shifts in [-max_disp/2, max_disp/2] but 0),
            as ``matcher.self_cost_min(left, radius)`` gives.
        ds_right: B x 1 x H x W, the same for the right image.

    Returns:
        B x 1 x H x W float32.
    """
    c1 = matched_cost(cost, disp_l)
    for name, ds in (("ds_left", ds_left), ("ds_right", ds_right)):
        _check_disparity(ds, name)
        if ds.shape != disp_l.shape:
            raise ValueError(f"{name} must be {tuple(disp_l.shape)}, got {tuple(ds.shape)}")
    width = disp_l.shape[3]
    if index == "exact":
        right_at = ds_right.to(torch.float32).gather(3, _target(disp_l).clamp_(0, width - 1))
    elif index == "uchar":
        height = disp_l.shape[2]
        rows = torch.arange(height, device=disp_l.device).view(1, 1, height, 1)
        flat = (rows * width + _target(disp_l) % 256).clamp_(max=height * width - 1)
        right_at = ds_right.to(torch.float32).flatten(2).gather(2, flat.flatten(2))
        right_at = right_at.view(disp_l.shape)
    else:
        raise ValueError(f"index must be 'exact' or 'uchar', got {index!r}")
    value = (ds_left.to(torch.float32) * right_at + DSM_EPS) / (c1 * c1 + DSM_EPS)
    return torch.where(torch.isfinite(c1) & ~torch.isnan(value), value, 0.0)
