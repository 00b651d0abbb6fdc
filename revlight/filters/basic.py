"""The trivial filter: keep every pixel that holds a disparity."""

from __future__ import annotations

from torch import Tensor

from revlight.matching.base import Matcher, Matching, accepts_arrays


class KeepValid:
    """``filter=none``: keeps every pixel whose disparity is valid (> 0)."""

    @accepts_arrays
    def __call__(
        self, matching: Matching, left: Tensor, right: Tensor, matcher: Matcher | None = None
    ) -> Tensor:
        """Returns the bool mask B x 1 x H x W of pixels with ``matching.disparity > 0``."""
        return matching.disparity > 0
