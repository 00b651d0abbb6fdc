"""Census block matching (BM): 5 x 5 census Hamming costs summed over a box, then WTA.

The cost volume is B x (max_disp+1) x H x W float32, contiguous (349 MiB at KITTI size,
1242 x 375 with max_disp 192). Boxes cut by the image border or by the impossible columns
``x - d < 0`` use their valid cells only, rescaled to the full box (see
:mod:`revlight.matching.census`), so every candidate with ``x - d >= 0`` is finite, d = 0
everywhere, and the rest is +inf.
"""

from __future__ import annotations

import torch
from torch import Tensor

from revlight.matching.base import Matcher, Matching, check_pair, fast_winner_take_all
from revlight.matching.census import (
    CensusCosts,
    census_cost_volume,
    census_transform,
    check_block,
    check_census_window,
    to_grey,
)


class BlockMatcher(Matcher):
    """Census block matching.

    Args:
        max_disp: the largest candidate disparity.
        census_window: census window side (3 or 5).
        block: side of the box the per-pixel Hamming costs are summed over (odd).
    """

    def __init__(self, max_disp: int = 192, census_window: int = 5, block: int = 5) -> None:
        super().__init__(max_disp)
        self.census_window = check_census_window(census_window)
        self.block = check_block(block)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(max_disp={self.max_disp}, census_window="
            f"{self.census_window}, block={self.block})"
        )

    def census(self, image: Tensor) -> Tensor:
        """Census codes B x 1 x H x W int32 of an image B x 3 x H x W (or B x 1 x H x W)."""
        return census_transform(to_grey(image), self.census_window)

    def cost_volume(self, left: Tensor, right: Tensor) -> Tensor:
        """B x (max_disp+1) x H x W float32 box-summed census costs; +inf where x - d < 0."""
        check_pair(left, right)
        return census_cost_volume(self.census(left), self.census(right), self.max_disp,
                                  self.block)

    def __call__(self, left: Tensor, right: Tensor) -> Matching:
        """Match a pair: :class:`Matching` with both views' disparities and the volume.

        The disparities are those of the shared :func:`winner_take_all` (ties to the smaller
        d, 0 where nothing is finite), read faster off the volume this matcher built.
        """
        cost = self.cost_volume(left, right)
        return fast_winner_take_all(cost)

    def self_cost_min(self, image: Tensor, radius: int) -> Tensor:
        """The lowest cost of matching an image against itself at a nonzero horizontal shift.

        For pixel x: min over shifts s in [-radius, radius], s != 0, with x - s inside the
        image, of the BM cost (same census and box) of x against x - s. Used by WILD's DSM.
        Negative shifts need no extra work: the box cost of x at -s equals the cost of x + s
        at +s (the same pairs of columns), so each positive shift's plane updates the running
        minimum at both places, and no volume is stored.

        Args:
            image: B x 3 x H x W (or B x 1 x H x W) float in [0, 1].
            radius: the largest |shift|, a positive integer (capped at W - 1).

        Returns:
            B x 1 x H x W float32; +inf where no shift is possible (an image 1 px wide).
        """
        if isinstance(radius, bool) or not isinstance(radius, int) or radius < 1:
            raise ValueError(f"radius must be a positive integer, got {radius!r}")
        check_pair(image, image)
        codes = self.census(image)
        costs = CensusCosts(codes, codes, self.block)
        width = codes.shape[-1]
        best = torch.full(codes.shape, torch.inf, dtype=torch.float32, device=image.device)
        for s in range(1, min(radius, width - 1) + 1):
            # Columns s..W-1 at shift +s hold the costs of columns 0..W-1-s at shift -s.
            plane = costs.plane(s)[..., s:]
            for view in (best[..., s:], best[..., :width - s]):
                torch.minimum(view, plane, out=view)
        return best
