"""Hole filling of a filtered disparity map, after Hirschmueller (TPAMI 2008, section 3.4).

The paper's "SGM/L hole-filling": the pixels a filter rejected are told apart as occlusions
(the right view sees something nearer where the pixel would match) or mismatches, and take a
value from the valid pixels around them, the background one for occlusions and a median for
mismatches, so the result is dense.

Everything is vectorised: the nearest valid pixel along a line in either sense comes from a
running maximum (``torch.cummax``) of valid positions; diagonals are turned into columns by
skewing the image.
"""

from __future__ import annotations

import torch
from torch import Tensor


def _nearest(values: Tensor, valid: Tensor, dim: int, backward: bool) -> tuple[Tensor, Tensor]:
    """Along ``dim``, the nearest valid value at or before each position (after, if backward).

    Returns:
        (value, distance): the value (NaN where none) and its distance in positions (+inf
        where none), both float32 of the input's shape.
    """
    size = values.shape[dim]
    shape = [1] * values.dim()
    shape[dim] = size
    pos = torch.arange(size, device=values.device).view(shape).expand(values.shape)
    if backward:  # mirror positions so "after" becomes "before", and flip back at the end
        values, valid = values.flip(dim), valid.flip(dim)
    index = torch.where(valid, pos, -1).cummax(dim).values
    found = index >= 0
    value = torch.where(found, values.gather(dim, index.clamp(min=0)), torch.nan)
    distance = torch.where(found, (pos - index).to(torch.float32), torch.inf)
    if backward:
        value, distance = value.flip(dim), distance.flip(dim)
    return value, distance


def _skew(x: Tensor, anti: bool, fill: float | bool) -> tuple[Tensor, Tensor]:
    """B x C x H x W -> B x C x H x (W + H - 1) with pixel (y, x) at column x + y (x + H-1-y
    when ``anti``), so each diagonal becomes a column; the rest is ``fill``.

    Returns:
        (skewed, column): the skewed tensor and the H x W column of each pixel in it.
    """
    batch, channels, height, width = x.shape
    y = torch.arange(height, device=x.device).view(height, 1)
    col = torch.arange(width, device=x.device).view(1, width) + (height - 1 - y if anti else y)
    out = torch.full((batch, channels, height, width + height - 1), fill, dtype=x.dtype,
                     device=x.device)
    return out.scatter_(3, col.expand(batch, channels, height, width), x), col


def _directions(values: Tensor, valid: Tensor, diagonals: bool = True) -> list[Tensor]:
    """The nearest valid value in each of 8 directions (4 without diagonals), NaN where none."""
    found = []
    for dim in (3, 2):  # left/right, then up/down
        for backward in (False, True):
            found.append(_nearest(values, valid, dim, backward)[0])
    if diagonals:
        batch, channels, height, width = values.shape
        for anti in (False, True):
            skewed, col = _skew(values, anti, 0.0)
            skewed_valid, _ = _skew(valid, anti, False)
            index = col.expand(batch, channels, height, width)
            for backward in (False, True):
                value = _nearest(skewed, skewed_valid, 2, backward)[0]
                found.append(value.gather(3, index))
    return found


def _lower_median(candidates: Tensor) -> Tensor:
    """Lower median along dim 1 of the non-NaN entries (NaN where there are none)."""
    count = (~torch.isnan(candidates)).sum(1, keepdim=True)
    ordered = candidates.sort(1).values  # NaN sorts last
    rank = torch.div(count - 1, 2, rounding_mode="floor").clamp(min=0)
    return torch.where(count > 0, ordered.gather(1, rank), torch.nan)


def _fill_along(values: Tensor, dim: int) -> Tensor:
    """Each NaN takes the nearest non-NaN value along ``dim`` (the lower one at equal
    distance); NaN stays where the whole line is NaN."""
    valid = ~torch.isnan(values)
    before, d_before = _nearest(values, valid, dim, backward=False)
    after, d_after = _nearest(values, valid, dim, backward=True)
    pick = torch.where(
        d_before < d_after, before,
        torch.where(d_after < d_before, after, torch.fmin(before, after)),
    )
    return torch.where(valid, values, pick)


def fill_holes(
    disparity: Tensor,
    mask: Tensor,
    disparity_right: Tensor | None = None,
    tolerance: float = 1.0,
    diagonals: bool = True,
) -> Tensor:
    """A dense disparity map from the kept pixels of a filtered one.

    Valid pixels (``mask`` True and disparity > 0) keep their value. Each other pixel is

    - an occlusion when the right view sees something nearer where it would match,
      ``d_R(x - round(d_L(x))) > d_L(x) + tolerance``, or when that match falls outside the
      image; every invalid pixel is an occlusion when ``disparity_right`` is None. It takes
      the lower (background) of the nearest valid values to its left and right on its row
      (the one found when only one side has any);
    - a mismatch otherwise. It takes the (lower) median of the nearest valid values in the
      8 directions (left, right, up, down and the diagonals; 4 with ``diagonals=False``)
      that have one.

    A pixel left without a value (no valid pixel on its row for an occlusion, or in any
    direction for a mismatch) takes the nearest value on its row, then on its column, once
    the others are filled: the result is dense (> 0 everywhere) whenever the image holds at
    least one valid pixel, and 0 where it holds none.

    Args:
        disparity: B x 1 x H x W left disparities (the matcher's, 0 = invalid).
        mask: bool B x 1 x H x W, True = kept by the filter.
        disparity_right: B x 1 x H x W right-view disparities, to tell occlusions from
            mismatches, or None.
        tolerance: pixels of the occlusion test.
        diagonals: also search the four diagonal directions for mismatches.

    Returns:
        B x 1 x H x W float32, dense.
    """
    if disparity.dim() != 4 or disparity.shape[1] != 1:
        raise ValueError(f"disparity must be B x 1 x H x W, got {tuple(disparity.shape)}")
    if mask.shape != disparity.shape:
        raise ValueError(f"mask {tuple(mask.shape)} must match disparity {tuple(disparity.shape)}")
    disp = disparity.to(torch.float32)
    valid = mask.to(torch.bool) & (disp > 0)
    if disparity_right is None:
        occluded = ~valid
    else:
        if disparity_right.shape != disparity.shape:
            raise ValueError(
                f"disparity_right {tuple(disparity_right.shape)} must match disparity "
                f"{tuple(disparity.shape)}"
            )
        width = disp.shape[3]
        x = torch.arange(width, device=disp.device).view(1, 1, 1, width)
        target = x - torch.round(disp).long()
        inside = (target >= 0) & (target < width)
        right_at = disparity_right.to(torch.float32).gather(3, target.clamp(0, width - 1))
        occluded = ~valid & (~inside | (right_at > disp + tolerance))
    mismatched = ~valid & ~occluded

    left_value = _nearest(disp, valid, 3, backward=False)[0]
    right_value = _nearest(disp, valid, 3, backward=True)[0]
    background = torch.fmin(left_value, right_value)  # NaN only where both sides are NaN
    out = torch.where(valid, disp, torch.nan)
    out = torch.where(occluded, background, out)
    if bool(mismatched.any()):
        candidates = torch.stack(_directions(disp, valid, diagonals), 1).squeeze(2)
        out = torch.where(mismatched, _lower_median(candidates), out)
    if bool(torch.isnan(out).any()):
        out = _fill_along(_fill_along(out, 3), 2)
    return torch.nan_to_num(out, nan=0.0)
