"""Census block matching (BM): 5 x 5 census Hamming costs summed over a box, then WTA.

By default (``edges="authors"``, ``grey="opencv"``) the costs are those of the BMVC 2017
program (Tosi et al., "Learning confidence measures in the wild") that made the paper's BM/W
proxies: census on OpenCV's 8-bit grey with ties setting the bit, codes 0 within 2 px of the
border, a right column ``x - d < 0`` replaced by column 0, boxes summed over their in-image
cells, and the sums divided by 600 (24 bits x 25 cells) so costs lie in [0, 1]. The volume is
B x (max_disp+1) x H x W float32, contiguous (349 MiB at KITTI size, 1242 x 375 with
max_disp 192), finite everywhere.

``edges="valid"`` is revlight's own treatment: candidates ``x - d < 0`` are +inf (the
matcher contract's impossible candidates) and boxes cut by the border or by those columns
use their valid cells rescaled to the full box (see :mod:`revlight.matching.census`), so the
left border is not biased towards any disparity.
"""

from __future__ import annotations

import torch
from torch import Tensor

from revlight import native as native_kernels
from revlight.matching.base import Matcher, Matching, check_pair, fast_winner_take_all
from revlight.matching.census import (
    CensusCosts,
    census_bits,
    census_cost_volume,
    census_transform,
    check_block,
    check_census_window,
    check_edges,
    opencv_grey,
    to_grey,
)

#: Grey conversions BM can match on.
GREYS = ("opencv", "luma")


class BlockMatcher(Matcher):
    """Census block matching.

    Args:
        max_disp: the largest candidate disparity.
        census_window: census window side (3 or 5).
        block: side of the box the per-pixel Hamming costs are summed over (odd).
        edges: ``"authors"`` (the program's border and ``x - d < 0`` handling) or
            ``"valid"`` (+inf for ``x - d < 0``, boxes rescaled from their valid cells); see
            the module docstring.
        grey: ``"opencv"``: census on the 8-bit grey levels of OpenCV's
            ``cvtColor(BGR2GRAY)``, as the program; ``"luma"``: on the float ITU-R 601 luma.
        native: whether the census, the ``"authors"`` volume, the self-matching and the
            winner-take-all of CPU tensors run in :mod:`revlight.native`'s C kernels (the
            same numbers, several times faster): ``"auto"`` (where they compile), true or
            false.
    """

    def __init__(
        self, max_disp: int = 192, census_window: int = 5, block: int = 5,
        edges: str = "authors", grey: str = "opencv", native: bool | str = "auto",
    ) -> None:
        super().__init__(max_disp)
        self.census_window = check_census_window(census_window)
        self.block = check_block(block)
        self.edges = check_edges(edges)
        if grey not in GREYS:
            raise ValueError(f"grey must be one of {', '.join(GREYS)}, got {grey!r}")
        self.grey = grey
        self.native = native_kernels.check_native(native)
        # Costs on the program's scale: box sums of Hamming distances / (bits x cells).
        self.scale = 1.0 / (census_bits(census_window) * block * block)
        # The native volume's memory, kept from frame to frame (see native.Buffers).
        self._volumes = native_kernels.Buffers()

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(max_disp={self.max_disp}, census_window="
            f"{self.census_window}, block={self.block}, edges={self.edges!r}, "
            f"grey={self.grey!r}, native={self.native!r})"
        )

    def census(self, image: Tensor) -> Tensor:
        """Census codes B x 1 x H x W int32 of an image B x 3 x H x W (or B x 1 x H x W).

        A bit is set when the neighbour is not brighter than the centre (ties set it), as in
        the program; with ``edges="authors"`` the codes within ``census_window // 2`` of the
        border are 0.
        """
        grey = opencv_grey(image) if self.grey == "opencv" else to_grey(image)
        return census_transform(grey, self.census_window, inclusive=True,
                                zero_border=self.edges == "authors", native=self.native)

    def cost_volume(self, left: Tensor, right: Tensor) -> Tensor:
        """B x (max_disp+1) x H x W float32 box-summed census costs in [0, 1].

        ``edges="valid"``: +inf where x - d < 0; ``"authors"``: finite everywhere.
        """
        check_pair(left, right)
        codes_left, codes_right = self.census(left), self.census(right)
        if self.edges == "authors" and native_kernels.use(self.native, left):
            return native_kernels.census_volume(codes_left, codes_right, self.max_disp + 1,
                                                self.block, self.scale, self._volumes)
        return census_cost_volume(codes_left, codes_right, self.max_disp, self.block,
                                  self.edges, self.scale)

    def __call__(self, left: Tensor, right: Tensor) -> Matching:
        """Match a pair: :class:`Matching` with both views' disparities and the volume.

        The disparities are those of the shared :func:`winner_take_all` (ties to the smaller
        d, 0 where nothing is finite), read faster off the volume this matcher built.
        """
        cost = self.cost_volume(left, right)
        if native_kernels.use(self.native, cost):
            disparity, disparity_right = native_kernels.winner_take_all(cost)
            return Matching(disparity=disparity, disparity_right=disparity_right, cost=cost)
        return fast_winner_take_all(cost)

    def self_cost_min(self, image: Tensor, radius: int) -> Tensor:
        """The lowest cost of matching an image against itself at a nonzero horizontal shift.

        For pixel x: min over shifts s in [-radius, radius], s != 0, of the BM cost (same
        census, box and scale) of x against x - s. Used by WILD's DSM.

        With ``edges="authors"`` every shift counts, a column x - s outside the image being
        replaced by column 0, as the program's self-matching volumes do. With
        ``edges="valid"`` only shifts with x - s inside the image count. Negative shifts need
        little extra work: the box cost of x at -s equals the cost of x + s at +s (the same
        pairs of columns), so each positive shift's plane updates the running minimum at
        both places; with ``"authors"`` that holds where neither box reaches a column
        replaced by column 0, and the few columns near the borders where it does not are
        computed directly. No volume is stored.

        Args:
            image: B x 3 x H x W (or B x 1 x H x W) float in [0, 1].
            radius: the largest |shift|, a positive integer (capped at W - 1 for "valid").

        Returns:
            B x 1 x H x W float32; +inf where no shift is possible (an image 1 px wide).
        """
        if isinstance(radius, bool) or not isinstance(radius, int) or radius < 1:
            raise ValueError(f"radius must be a positive integer, got {radius!r}")
        check_pair(image, image)
        codes = self.census(image)
        if self.edges == "authors" and native_kernels.use(self.native, image):
            best = native_kernels.census_self_min(codes, radius, self.block)
            return best.to(torch.float32).mul_(self.scale)
        costs = CensusCosts(codes, codes, self.block, self.edges, self.scale)
        width = codes.shape[-1]
        best = torch.full(codes.shape, torch.inf, dtype=torch.float32, device=image.device)
        if self.edges == "authors":
            return self._self_cost_min_authors(costs, radius)
        for s in range(1, min(radius, width - 1) + 1):
            # Columns s..W-1 at shift +s hold the costs of columns 0..W-1-s at shift -s.
            plane = costs.plane(s)[..., s:]
            for view in (best[..., s:], best[..., :width - s]):
                torch.minimum(view, plane, out=view)
        return best

    def _self_cost_min_authors(self, costs: CensusCosts, radius: int) -> Tensor:
        """self_cost_min with ``edges="authors"``: integer box sums, scaled once at the end
        (the minimum of the scaled costs is the scaled minimum, bit for bit)."""
        batch, _, height, width = costs.shape
        r = self.block // 2
        best = torch.full(costs.shape, torch.iinfo(torch.int32).max, dtype=torch.int32,
                          device=costs.left.device)
        for s in range(1, radius + 1):
            plane = costs.sums(s)
            torch.minimum(best, plane, out=best)
            # Shift -s at x is shift +s at x + s where neither box reaches a column that
            # stands in for one outside the image: r <= x < W - s - r.
            lo, hi = r, width - s - r
            if hi > lo:
                view = best[..., lo:hi]
                torch.minimum(view, plane[..., lo + s:hi + s], out=view)
                strips = [(0, min(r, width)), (hi, width)]
            else:
                strips = [(0, width)]
            for c0, c1 in strips:
                if c1 > c0:
                    view = best[..., c0:c1]
                    torch.minimum(view, costs.column_sums(-s, c0, c1), out=view)
        return best.to(torch.float32).mul_(self.scale)
