"""WILD (``filter=wild``): the "W" of the BM/W proxies.

After "Learning confidence measures in the wild" (Tosi et al., BMVC 2017) as the ECCV 2020
paper uses it: seven confidence measures of the matcher's cost volume and disparity map
(:mod:`revlight.filters.confidence`); each non-binary one marks the top share of the pixels
of its image; a pixel is kept when every chosen measure marks it (binary ones: their flag)
and its disparity is not 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import Tensor

from revlight import native as native_kernels
from revlight.filters import confidence
from revlight.matching.base import Matcher, Matching, accepts_arrays

#: Every measure WILD knows, in the paper's order; the binary ones are flags, not ranks.
MEASURES: tuple[str, ...] = ("da", "ds", "lrc", "apkr", "dsm", "uc", "med")
BINARY: frozenset[str] = frozenset({"lrc", "uc", "med"})


def top_share(values: Tensor, top: float, ties: str = "all") -> Tensor:
    """Marks, per image, the pixels whose value is among the top ``top`` share.

    NaN ranks lowest.

    Args:
        values: B x 1 x H x W.
        top: share in (0, 1].
        ties: ``"all"``: the threshold is the k-th largest value of the image,
            k = ceil(top * H * W), and every pixel at or above it is marked, so ties at the
            threshold are all marked (the share can then exceed ``top``). ``"first"``: as the
            BMVC 2017 program, exactly k = floor(top * H * W) + 1 pixels (the product in
            float32), the first ones of a sort by decreasing value in which tied pixels keep
            their raster order (what the program's merge sort, then reversed, leaves).

    Returns:
        bool B x 1 x H x W.
    """
    confidence._check_ties(ties)
    batch = values.shape[0]
    flat = torch.nan_to_num(values.reshape(batch, -1).to(torch.float32), nan=-math.inf)
    count = flat.shape[1]
    if ties == "first":
        product = torch.tensor(count, dtype=torch.float32) * torch.tensor(top, dtype=torch.float32)
        k = min(count, int(math.floor(product.item())) + 1)
    else:
        k = min(count, max(1, math.ceil(top * count - 1e-9)))
    threshold = flat.kthvalue(count - k + 1, dim=1).values[:, None]  # the k-th largest
    if ties == "all":
        return (flat >= threshold).view(values.shape)
    above = flat > threshold
    at = flat == threshold
    # The tied pixels fill the remaining places in raster order.
    room = k - above.sum(1, keepdim=True)
    return (above | (at & (at.cumsum(1) <= room))).view(values.shape)


class WILD:
    """``filter=wild``: keep the pixels every chosen confidence measure trusts.

    The defaults reproduce the BMVC 2017 program (Tosi et al.) the paper ran; five options
    (apkr_mode, ties, med_border, dsm_index, lrc_valid) keep revlight's own variants, each
    changing one measure (ties also the top shares' cut), and ``compile`` only how APKR is
    computed:

    Args:
        measures: which of da, ds, lrc, apkr, dsm, uc, med to use (all seven by default, as
            the authors did). dsm needs a matcher with ``self_cost_min`` (BM has it).
        top: share of the pixels each non-binary measure marks (the paper's 0.4).
        tolerance: LRC and MED tolerance in pixels (the paper's 1).
        med_window, da_window, ds_window, apkr_window: odd window sides of MED, DA, DS
            (11) and APKR (25).
        apkr_mode: ``"authors"``: the window's costs read at the centre pixel's c1 and c2m
            candidates (the program); ``"own"``: the box sum of each pixel's own peak ratio
            (Kim et al.'s average peak ratio). See :func:`confidence.apkr`.
        ties: ``"first"``: a top share holds exactly floor(top * N) + 1 pixels, ties in
            raster order, and UC keeps the leftmost of tied matches (the program);
            ``"all"``: every pixel tied at the threshold or for the best match is kept.
        med_border: ``"replicate"``: MED's median of the 8-bit map with replicated borders,
            as OpenCV's ``medianBlur`` in the program; ``"valid"``: the median of the
            in-image pixels.
        dsm_index: ``"uchar"``: DSM reads the right view at column (x - d1) mod 256, as the
            program's 8-bit index does; ``"exact"``: at x - d1.
        lrc_valid: LRC also fails where either view's disparity is 0 (revlight's); off by
            default, as the program, where a right 0 confirms a left 1.
        compile: whether ``apkr_mode="authors"`` compiles its window loop with
            ``torch.compile`` (true, false, or "auto": for images of at least 2**17 pixels).
            The same sums up to float rounding; see :func:`confidence.apkr_at_centre`.
        native: whether DA, DS, MED and APKR's scan and window sums (``apkr_mode=
            "authors"``) run in :mod:`revlight.native`'s C kernels on CPU tensors: "auto"
            (where they compile; ``compile`` then plays no part), true or false.
    """

    def __init__(
        self,
        measures: Sequence[str] = MEASURES,
        top: float = 0.4,
        tolerance: float = 1.0,
        med_window: int = 11,
        da_window: int = 11,
        ds_window: int = 11,
        apkr_window: int = 25,
        apkr_mode: str = "authors",
        ties: str = "first",
        med_border: str = "replicate",
        dsm_index: str = "uchar",
        lrc_valid: bool = False,
        compile: bool | str = "auto",
        native: bool | str = "auto",
    ) -> None:
        if isinstance(measures, str) or not isinstance(measures, Sequence) or not measures:
            raise ValueError(
                f"measures must be a non-empty list of names out of {', '.join(MEASURES)}; "
                f"got {measures!r}"
            )
        unknown = [m for m in measures if m not in MEASURES]
        if unknown:
            raise ValueError(
                f"unknown WILD measure(s) {', '.join(repr(m) for m in unknown)}; "
                f"known: {', '.join(MEASURES)}"
            )
        if isinstance(top, bool) or not isinstance(top, (int, float)) or not 0 < top <= 1:
            raise ValueError(f"top must be a share in (0, 1], got {top!r}")
        if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or tolerance < 0:
            raise ValueError(f"tolerance must be a number >= 0, got {tolerance!r}")
        windows = {"med_window": med_window, "da_window": da_window, "ds_window": ds_window,
                   "apkr_window": apkr_window}
        for name, window in windows.items():
            confidence._check_window(window, name)
        self.measures = tuple(dict.fromkeys(measures))  # in the given order, once each
        self.top = float(top)
        self.tolerance = float(tolerance)
        self.med_window, self.da_window = med_window, da_window
        self.ds_window, self.apkr_window = ds_window, apkr_window
        choices = {"apkr_mode": (apkr_mode, ("authors", "own")),
                   "ties": (ties, confidence.TIES),
                   "med_border": (med_border, ("replicate", "valid")),
                   "dsm_index": (dsm_index, ("uchar", "exact"))}
        for name, (value, allowed) in choices.items():
            if value not in allowed:
                raise ValueError(f"{name} must be one of {', '.join(allowed)}, got {value!r}")
        if not isinstance(lrc_valid, bool):
            raise ValueError(f"lrc_valid must be true or false, got {lrc_valid!r}")
        if compile not in (True, False, "auto"):
            raise ValueError(f"compile must be true, false or 'auto', got {compile!r}")
        self.apkr_mode, self.ties, self.med_border = apkr_mode, ties, med_border
        self.dsm_index, self.lrc_valid, self.compile = dsm_index, lrc_valid, compile
        self.native = native_kernels.check_native(native)

    def __repr__(self) -> str:
        return (
            f"WILD(measures={list(self.measures)}, top={self.top}, tolerance={self.tolerance}, "
            f"med_window={self.med_window}, da_window={self.da_window}, "
            f"ds_window={self.ds_window}, apkr_window={self.apkr_window}, "
            f"apkr_mode={self.apkr_mode!r}, ties={self.ties!r}, med_border={self.med_border!r}, "
            f"dsm_index={self.dsm_index!r}, lrc_valid={self.lrc_valid}, "
            f"compile={self.compile!r}, native={self.native!r})"
        )

    def confidences(
        self, matching: Matching, left: Tensor, right: Tensor, matcher: Matcher | None = None
    ) -> dict[str, Tensor]:
        """Each chosen measure's map B x 1 x H x W (higher = more confident), by name.

        Raises:
            ValueError: the matching lacks what a measure needs (a cost volume, the
                right-view disparity, or a matcher with ``self_cost_min`` for dsm).
        """
        who = type(matcher).__name__ if matcher is not None else "the matcher"
        cost, disp = matching.cost, matching.disparity
        if cost is None:
            raise ValueError(
                f"filter 'wild' needs a cost volume; {who} gives none (Matching.cost is None): "
                "use a matcher with a cost volume, such as bm"
            )
        maps: dict[str, Tensor] = {}
        for name in self.measures:
            if name == "da":
                maps[name] = confidence.disparity_agreement(disp, self.da_window, self.native)
            elif name == "ds":
                maps[name] = confidence.disparity_scattering(disp, self.ds_window, self.native)
            elif name == "med":
                maps[name] = confidence.median_consistency(disp, self.med_window, self.tolerance,
                                                           self.med_border, self.native)
            elif name == "apkr":
                maps[name] = confidence.apkr(cost, disp, self.apkr_window, self.apkr_mode,
                                             self.compile, self.native)
            elif name == "uc":
                maps[name] = confidence.uniqueness(cost, disp, self.ties)
            elif name == "lrc":
                if matching.disparity_right is None:
                    raise ValueError(
                        f"WILD measure 'lrc' needs the right-view disparity; {who} gives none "
                        "(Matching.disparity_right is None): drop 'lrc' from measures"
                    )
                maps[name] = confidence.lrc(disp, matching.disparity_right, self.tolerance,
                                            self.lrc_valid)
            elif name == "dsm":
                ds_left, ds_right = self._self_matching(cost, left, right, matcher, who)
                maps[name] = confidence.dsm(cost, disp, ds_left, ds_right, self.dsm_index)
        return maps

    def check_matcher(self, matcher: Matcher) -> None:
        """Fail before any work where ``matcher`` lacks what the measures need (the proxy
        source calls it when it is built).

        Raises:
            ValueError: ``dsm`` with a matcher without ``self_cost_min`` (``sgm``, OpenCV's).
        """
        if "dsm" in self.measures and not callable(getattr(matcher, "self_cost_min", None)):
            raise ValueError(
                f"filter=wild's measure 'dsm' needs matcher.self_cost_min(image, radius), which "
                f"{type(matcher).__name__} lacks: use matcher=bm (BM/W), or filter=lrc for "
                "SGM/L, or drop 'dsm' from filter.measures")

    def _self_matching(
        self, cost: Tensor, left: Tensor, right: Tensor, matcher: Matcher | None, who: str
    ) -> tuple[Tensor, Tensor]:
        self_cost_min = getattr(matcher, "self_cost_min", None)
        if not callable(self_cost_min):
            raise ValueError(
                f"WILD measure 'dsm' needs matcher.self_cost_min(image, radius) (the lowest "
                f"cost of matching an image against itself); {who} has none: use matcher=bm "
                "or drop 'dsm' from measures"
            )
        if left is None or right is None:
            raise ValueError("WILD measure 'dsm' needs the left and right images")
        radius = (cost.shape[1] - 1) // 2  # max_disp // 2, as the authors'
        return self_cost_min(left, radius=radius), self_cost_min(right, radius=radius)

    @accepts_arrays
    def __call__(
        self, matching: Matching, left: Tensor, right: Tensor, matcher: Matcher | None = None
    ) -> Tensor:
        """Returns the bool mask B x 1 x H x W of the pixels every measure marks, d1 != 0."""
        keep = matching.disparity != 0
        for name, values in self.confidences(matching, left, right, matcher).items():
            keep &= values > 0.5 if name in BINARY else top_share(values, self.top, self.ties)
        return keep
