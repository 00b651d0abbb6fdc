"""The left-right consistency check (``filter=lrc``): the "L" of the SGM/L proxies."""

from __future__ import annotations

import torch
from torch import Tensor

from revlight.matching.base import Matcher, Matching, accepts_arrays


def left_right_check(
    disp_left: Tensor, disp_right: Tensor, tolerance: float = 1.0, require_valid: bool = True
) -> Tensor:
    """Pixels whose left disparity the right view confirms.

    Left pixel x with disparity d_L(x) matches right pixel t = x - round(d_L(x)); it passes
    when ``|d_L(x) - d_R(t)| <= tolerance``. It fails when t falls outside the image, or, with
    ``require_valid``, when either disparity is invalid (<= 0): an invalid right value would
    otherwise "confirm" any left disparity up to the tolerance (as it does in the BMVC 2017
    program, whose WILD check has no such requirement).

    Args:
        disp_left: B x 1 x H x W left-view disparities (0 = invalid).
        disp_right: B x 1 x H x W right-view disparities (right x matches left x + d).
        tolerance: the largest accepted difference, in pixels.
        require_valid: fail where either disparity is <= 0.

    Returns:
        bool B x 1 x H x W, True where the check passes.
    """
    if disp_left.shape != disp_right.shape or disp_left.dim() != 4 or disp_left.shape[1] != 1:
        raise ValueError(
            "left and right disparities must both be B x 1 x H x W, got "
            f"{tuple(disp_left.shape)} and {tuple(disp_right.shape)}"
        )
    width = disp_left.shape[3]
    x = torch.arange(width, device=disp_left.device).view(1, 1, 1, width)
    target = x - torch.round(disp_left).long()
    inside = (target >= 0) & (target < width)
    right_at = disp_right.gather(3, target.clamp(0, width - 1))
    passed = inside & ((disp_left - right_at).abs() <= tolerance)
    if require_valid:
        passed &= (disp_left > 0) & (right_at > 0)
    return passed


class LeftRightCheck:
    """``filter=lrc``: keeps the pixels that pass :func:`left_right_check`.

    Args:
        tolerance: the largest accepted left-right difference, in pixels (the paper's 1).
    """

    def __init__(self, tolerance: float = 1.0) -> None:
        if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or tolerance < 0:
            raise ValueError(f"tolerance must be a number >= 0, got {tolerance!r}")
        self.tolerance = float(tolerance)

    def __repr__(self) -> str:
        return f"LeftRightCheck(tolerance={self.tolerance})"

    @accepts_arrays
    def __call__(
        self, matching: Matching, left: Tensor, right: Tensor, matcher: Matcher | None = None
    ) -> Tensor:
        """Returns the bool mask B x 1 x H x W of left-right consistent pixels.

        Raises:
            ValueError: the matching has no right-view disparity.
        """
        if matching.disparity_right is None:
            raise ValueError(
                f"filter 'lrc' needs the right-view disparity, but the matcher "
                f"{type(matcher).__name__ if matcher is not None else '(unknown)'} gives no "
                "right-view disparity (Matching.disparity_right is None)"
            )
        return left_right_check(matching.disparity, matching.disparity_right, self.tolerance)
