"""Confidence filters: LRC, the seven WILD measures on hand-computed volumes, the WILD
selection, and hole filling."""

from __future__ import annotations

import math
import warnings

import pytest
import torch

import revlight
from revlight.filters import confidence as C
from revlight.filters.holefill import fill_holes
from revlight.filters.lrc import LeftRightCheck, left_right_check
from revlight.filters.wild import WILD, top_share
from revlight.matching.base import Matching, winner_take_all
from helpers import skip_without_native

INF = math.inf


def grid(*rows):
    """A B=1 x 1 x H x W float map from rows."""
    return torch.tensor([[list(rows)]], dtype=torch.float32)


# The hand-made volume: B = 1, candidates d = 0..3, H = 3, W = 5; each pixel's curve
# [c(0), c(1), c(2), c(3)], +inf where x - d < 0.
CURVES = [
    [[2, INF, INF, INF], [5, 1, INF, INF], [4, 6, 0, INF], [3, 8, 7, 1], [9, 2, 6, 4]],
    [[3, INF, INF, INF], [6, 2, INF, INF], [5, 1, 3, INF], [7, 1, 5, 3], [8, 3, 1, 1]],
    [[1, INF, INF, INF], [4, 2, INF, INF], [6, 3, 3, INF], [4, 2, 6, 2], [5, 5, 1, 7]],
]
VOLUME = torch.tensor(CURVES, dtype=torch.float32).permute(2, 0, 1).unsqueeze(0)  # 1x4x3x5
# Winner-take-all (ties to the smaller d): the curves' minima.
D1 = grid([0, 1, 2, 3, 1],
          [0, 1, 1, 1, 2],   # (1, 4): tie between d = 2 and 3 -> 2
          [0, 1, 1, 1, 2])   # (2, 2): tie 1/2 -> 1; (2, 3): tie 1/3 -> 1
C1 = grid([2, 1, 0, 1, 2],
          [3, 2, 1, 1, 1],
          [1, 2, 3, 2, 1])


class SelfMatcher:
    """A stand-in matcher that only provides self_cost_min, returning fixed maps."""

    def __init__(self, ds_left, ds_right):
        self.ds_left, self.ds_right, self.radii = ds_left, ds_right, []

    def self_cost_min(self, image, radius):
        self.radii.append(radius)
        return self.ds_left if image is LEFT else self.ds_right


LEFT, RIGHT = torch.zeros(1, 3, 3, 5), torch.ones(1, 3, 3, 5)
# WILD with revlight's own variant of every option the program's defaults replace.
REVLIGHT = {"apkr_mode": "own", "ties": "all", "med_border": "valid", "dsm_index": "exact",
            "lrc_valid": True}
DS_LEFT = torch.full((1, 1, 3, 5), 2.0)
DS_RIGHT = grid([1, 2, 3, 4, 5], [1, 2, 3, 4, 5], [1, 2, 3, 4, 5])


def test_hand_volume_winner_take_all_and_c1():
    matching = winner_take_all(VOLUME)
    assert torch.equal(matching.disparity, D1)
    assert torch.equal(C.matched_cost(VOLUME, D1), C1)


# -- LRC --------------------------------------------------------------------------------------
def test_left_right_check_rows():
    # x:          0    1    2    3    4    5
    d_left = grid([0, 1, 1, 3, 2, 7])
    d_right = grid([1, 3, 3, 0, 0, 0])
    # x0: invalid (0); x1 -> right 0: |1 - 1| = 0 keeps; x2 -> right 1: |1 - 3| = 2 fails;
    # x3 -> right 0: |3 - 1| = 2 fails; x4 -> right 2: |2 - 3| = 1 keeps (tolerance is
    # inclusive); x5 -> right -2: outside the image, fails.
    expected = torch.tensor([[[[False, True, False, False, True, False]]]])
    assert torch.equal(left_right_check(d_left, d_right, 1.0), expected)
    loose = torch.tensor([[[[False, True, True, True, True, False]]]])
    assert torch.equal(left_right_check(d_left, d_right, 2.0), loose)
    # The right disparity is read at the rounded position: 1.4 reads right x = 0.
    assert left_right_check(grid([0, 1.4]), grid([1, 0]), 1.0).tolist() == [[[[False, True]]]]
    # An invalid right value confirms nothing, even within the tolerance.
    assert left_right_check(grid([0, 1]), grid([0, 0]), 1.0).tolist() == [[[[False, False]]]]


def test_lrc_filter_and_measure():
    d_left, d_right = grid([0, 1, 1, 3, 2, 7]), grid([1, 3, 3, 0, 0, 0])
    mask = LeftRightCheck()(Matching(d_left, d_right, None), None, None, None)
    assert mask.dtype == torch.bool and mask.tolist() == [[[[False, True, False, False, True,
                                                            False]]]]
    assert C.lrc(d_left, d_right).tolist() == [[[[0.0, 1.0, 0.0, 0.0, 1.0, 0.0]]]]
    assert isinstance(revlight.build("filter", "lrc", tolerance=2.0), LeftRightCheck)


def test_lrc_without_right_disparity_says_so():
    class NoRight:
        pass

    with pytest.raises(ValueError, match="NoRight gives no right-view disparity"):
        LeftRightCheck()(Matching(grid([1, 2])), None, None, NoRight())
    with pytest.raises(ValueError, match="tolerance"):
        LeftRightCheck(tolerance=-1)


# -- the WILD measures on the hand volume -------------------------------------------------------
def test_second_minimum_and_peak_ratio():
    # Local minimum: c(d) < c(d-1) and c(d) <= c(d+1), c(-1) = c(4) = inf; not the pixel's d1.
    # (0,2) [4,6,0,-]: d0 is a minimum -> 4.  (0,3) [3,8,7,1]: d0 -> 3.  (0,4) [9,2,6,4]: d3 -> 4.
    # (1,3) [7,1,5,3]: d3 -> 3.  (2,3) [4,2,6,2]: d3 -> 2 (a second valley as low as the first).
    # (2,4) [5,5,1,7]: d0 (5 <= 5) -> 5.  (1,4) [8,3,1,1]: the plateau 1,1 is one valley, its
    # first candidate d1 = 2; no other minimum -> fallback: largest finite cost 8. Likewise the
    # one-valley curves: (0,1) -> 5, (1,1) -> 6, (1,2) -> 5, (2,1) -> 4, (2,2) [6,3,3] -> 6,
    # and column 0 (one finite candidate) -> c1 itself.
    expected = grid([2, 5, 4, 3, 4],
                    [3, 6, 5, 3, 8],
                    [1, 4, 6, 2, 5])
    assert torch.equal(C.second_minimum(VOLUME, D1), expected)
    # Chunking by rows gives the same.
    assert torch.equal(C.second_minimum(VOLUME, D1, chunk_elements=1), expected)
    ratio = (expected + 0.01) / (C1 + 0.01)
    assert torch.allclose(C.peak_ratio(VOLUME, D1), ratio)
    assert C.peak_ratio(VOLUME, D1)[0, 0, 0, 2].item() == pytest.approx(4.01 / 0.01)
    # A curve holding NaN is not trusted: ratio 0 there, the other pixels unchanged.
    broken = VOLUME.clone()
    broken[0, 0, 1, 3] = math.nan  # not its d1 (1): c1 stays finite
    expected_ratio = ratio.clone()
    expected_ratio[0, 0, 1, 3] = 0
    assert torch.allclose(C.peak_ratio(broken, D1), expected_ratio)


def test_apkr_windows():
    ratio = (grid([2, 5, 4, 3, 4], [3, 6, 5, 3, 8], [1, 4, 6, 2, 5]) + 0.01) / (C1 + 0.01)
    assert torch.allclose(C.apkr(VOLUME, D1, window=1), ratio)
    apkr3 = C.apkr(VOLUME, D1, window=3)
    # Interior (1, 2): the plain sum of the 3 x 3 ratios of columns 1..3.
    assert apkr3[0, 0, 1, 2].item() == pytest.approx(ratio[0, 0, :, 1:4].sum().item(), rel=1e-5)
    # Corner (0, 0): 4 in-image ratios, their mean times the window's 9 pixels.
    corner = ratio[0, 0, :2, :2].mean().item() * 9
    assert apkr3[0, 0, 0, 0].item() == pytest.approx(corner, rel=1e-5)
    with pytest.raises(ValueError, match="odd"):
        C.apkr(VOLUME, D1, window=4)


def test_uniqueness_lowest_cost_wins_and_ties_keep():
    # Row 0: x1, x2, x3 all map to right x = 0 with c1 = 1, 0, 1 -> only x2 keeps it;
    #        x4 maps to right 3 alone; x0 has d1 = 0 (invalid) -> 0.
    # Row 1: x3 and x4 both map to right 2 with c1 = 1 and 1: a tie, both keep.
    # Row 2: x3 and x4 both map to right 2 with c1 = 2 and 1: x4 wins.
    expected = grid([0, 0, 1, 0, 1],
                    [0, 1, 1, 1, 1],
                    [0, 1, 1, 0, 1])
    assert torch.equal(C.uniqueness(VOLUME, D1), expected)


def test_median_consistency_lower_median_at_borders():
    # 3 x 3 windows over D1, in-image pixels only. (0, 3): value 3, window [2,3,1 / 1,1,2]
    # sorted 1,1,1,2,2,3: the lower median (rank 3 of 6) is 1, |3 - 1| = 2 > 1 -> 0.
    # Everything else is within 1 of its median.
    expected = torch.ones(1, 1, 3, 5)
    expected[0, 0, 0, 3] = 0
    assert torch.equal(C.median_consistency(D1, window=3, tolerance=1.0), expected)
    # Tolerance 0 also rejects (0, 2) (2 vs median 1), (1, 4) ([3,1 / 1,2 / 1,2] -> 1) and
    # (2, 4) ([1,2 / 1,2] sorted 1,1,2,2: lower median 1, not 1.5).
    strict = expected.clone()
    strict[0, 0, 0, 2] = strict[0, 0, 1, 4] = strict[0, 0, 2, 4] = 0
    assert torch.equal(C.median_consistency(D1, window=3, tolerance=0.0), strict)
    assert torch.equal(C.median_consistency(D1, window=1), torch.ones(1, 1, 3, 5))


def test_disparity_agreement_counts():
    # Share of the in-image 3 x 3 window equal to the centre (integer d1: |diff| < 1).
    expected = grid([2 / 4, 3 / 6, 1 / 6, 1 / 6, 2 / 4],
                    [3 / 6, 5 / 9, 7 / 9, 5 / 9, 2 / 6],
                    [2 / 4, 4 / 6, 6 / 6, 4 / 6, 2 / 4])
    assert torch.allclose(C.disparity_agreement(D1, window=3), expected)
    # Sub-pixel values agree when closer than 1: 1.5 agrees with 1 and 2, not with 2.5.
    da = C.disparity_agreement(grid([1.0, 1.5, 2.5]), window=3)
    assert torch.allclose(da, grid([2 / 2, 2 / 3, 1 / 2]))


def test_disparity_scattering_counts():
    # Distinct values / in-image pixels of each 3 x 3 window.
    ratio = grid([2 / 4, 3 / 6, 3 / 6, 3 / 6, 3 / 4],
                 [2 / 6, 3 / 9, 3 / 9, 3 / 9, 3 / 6],
                 [2 / 4, 2 / 6, 1 / 6, 2 / 6, 2 / 4])
    assert torch.allclose(C.disparity_scattering(D1, window=3), -torch.log(ratio))
    # Values beyond one 62-bit word, and many distinct ones: a 1 x 7 row, window 5.
    row = grid([0, 61, 62, 200, 200, 125, 0])
    counts = [3 / 3, 4 / 4, 4 / 5, 4 / 5, 4 / 5, 3 / 4, 3 / 3]
    assert torch.allclose(C.disparity_scattering(row, window=5), -torch.log(grid(counts)))


def test_dsm_hand_values():
    # (DS_L(x) * DS_R(x - d1) + 0.001) / (c1^2 + 0.001), DS_L = 2, DS_R(x) = x + 1.
    # Right columns x - d1: row 0 [0,0,0,0,3], rows 1 and 2 [0,0,1,2,2].
    numerators = grid([2, 2, 2, 2, 8], [2, 2, 4, 6, 6], [2, 2, 4, 6, 6]) + 0.001
    expected = numerators / (C1 * C1 + 0.001)
    assert torch.allclose(C.dsm(VOLUME, D1, DS_LEFT, DS_RIGHT), expected)
    assert C.dsm(VOLUME, D1, DS_LEFT, DS_RIGHT)[0, 0, 0, 2].item() == pytest.approx(2001.0)


def test_measures_are_batched():
    volume = torch.cat([VOLUME, VOLUME.flip(3)])  # any second image
    disp = winner_take_all(volume).disparity
    for fn in (C.uniqueness, C.peak_ratio, lambda c, d: C.apkr(c, d, 3)):
        both = fn(volume, disp)
        assert torch.equal(both[1:], fn(volume[1:], disp[1:]))
        assert torch.equal(both[:1], fn(VOLUME, D1))


# -- the measures as the BMVC 2017 program computes them ----------------------------------------
@pytest.mark.parametrize("native", [False, True], ids=["torch", "native"])
def test_second_minimum_index_strict_minima_first_of_equals_else_zero(native):
    skip_without_native(native)
    # Strict local minima (below both neighbours; one neighbour at the ends), not d1's own:
    # (0,4) [9,2,6,4] -> 3; (1,3) [7,1,5,3] -> 3; (2,3) [4,2,6,2] -> 3. The plateau
    # (1,4) [8,3,1,1] and (2,4) [5,5,1,7] have no other minimum: 0, as every single valley.
    expected = torch.tensor([[[[0, 0, 0, 0, 3], [0, 0, 0, 3, 0], [0, 0, 0, 3, 0]]]])
    assert torch.equal(C.second_minimum_index(VOLUME, D1, native=native), expected)
    assert torch.equal(C.second_minimum_index(VOLUME, D1, 1, native=native), expected)
    # Two other minima of equal cost 3 (d3, d5): the lowest, then the first; d0 is not one.
    curve = torch.tensor([5.0, 2, 7, 3, 9, 3, 8]).view(1, 7, 1, 1)
    assert C.second_minimum_index(curve, torch.ones(1, 1, 1, 1), native=native).item() == 3


@pytest.mark.parametrize("native", [False, True], ids=["torch", "native"])
def test_apkr_at_centre_reads_the_window_at_the_centre_candidates(native):
    skip_without_native(native)
    g = torch.Generator().manual_seed(2)
    cost = torch.rand(2, 5, 7, 9, generator=g)
    c1 = torch.randint(0, 5, (2, 1, 7, 9), generator=g)
    c2 = torch.randint(0, 5, (2, 1, 7, 9), generator=g)
    got = C.apkr_at_centre(cost, c1, c2, window=5, native=native)
    also = C.apkr_at_centre(cost, c1, c2, window=5, chunk_elements=1, native=native)
    for b in range(2):
        for y in range(7):
            for x in range(9):
                total = 0.0
                for yy in range(max(0, y - 2), min(7, y + 3)):
                    for xx in range(max(0, x - 2), min(9, x + 3)):
                        total += ((cost[b, c2[b, 0, y, x], yy, xx] + 0.01)
                                  / (cost[b, c1[b, 0, y, x], yy, xx] + 0.01)).item()
                assert got[b, 0, y, x].item() == pytest.approx(total, rel=1e-5)
    assert torch.allclose(got, also)
    # mode="authors" reads the candidates off d1 and second_minimum_index.
    d1 = winner_take_all(VOLUME.nan_to_num(posinf=50.0)).disparity
    finite = VOLUME.nan_to_num(posinf=50.0)
    assert torch.equal(C.apkr(finite, d1, 3, mode="authors", native=native), C.apkr_at_centre(
        finite, d1.long(), C.second_minimum_index(finite, d1, native=native), 3, native=native))


def test_median_with_replicated_border_as_medianblur():
    cv2 = pytest.importorskip("cv2")
    g = torch.Generator().manual_seed(1)
    disp = torch.randint(0, 6, (1, 1, 9, 12), generator=g).float()
    disp[0, 0, 0, 0] = 300  # saturates to 255 in the 8-bit map
    median = torch.from_numpy(cv2.medianBlur(disp[0, 0].clamp(max=255).byte().numpy(), 5))
    expected = ((disp[0, 0].clamp(max=255) - median.float()).abs() <= 1).float()
    got = C.median_consistency(disp, window=5, tolerance=1.0, border="replicate")
    assert torch.equal(got[0, 0], expected)
    assert not torch.equal(got, C.median_consistency(disp, 5, 1.0))  # the border differs


def test_uniqueness_first_of_ties_and_zero_competes():
    # Row 1: x3 and x4 tie for right 2 (c1 1 and 1): the leftmost, x3, keeps it.
    # Row 0: x0 (d1 = 0, c1 = 2) competes for right 0 with x1..x3 (1, 0, 1): x2 still wins.
    # Row 2: x0 (d1 = 0, c1 = 1) beats x1 (c1 2) for right 0 (WILD drops d1 = 0 later).
    expected = grid([0, 0, 1, 0, 1],
                    [0, 1, 1, 1, 0],
                    [1, 0, 1, 0, 1])
    assert torch.equal(C.uniqueness(VOLUME, D1, ties="first"), expected)
    with pytest.raises(ValueError, match="ties must be one of all, first"):
        C.uniqueness(VOLUME, D1, ties="last")


def test_lrc_without_the_validity_requirement():
    left = grid([1, 1, 3, 2])
    right = grid([0, 1, 0, 0])
    # x0: target -1 outside -> 0. x1: right(0) = 0, |1 - 0| <= 1 -> 1 (valid-only: 0).
    # x2: right(-1) outside. x3: right(1) = 1 -> 1.
    assert C.lrc(left, right, 1.0, require_valid=False).tolist() == [[[[0, 1, 0, 1]]]]
    assert C.lrc(left, right, 1.0).tolist() == [[[[0, 0, 0, 1]]]]


def test_dsm_reads_the_right_view_at_an_8_bit_column():
    width = 300
    disp = torch.full((1, 1, 2, width), 10.0)
    ds = torch.arange(2 * width, dtype=torch.float32).view(1, 1, 2, width)  # its flat index
    cost = torch.zeros(1, 11, 2, width)
    value = C.dsm(cost, disp, torch.ones_like(ds), ds, index="uchar")
    # Read at (x - 10) mod 256 in the same row: column 266 -> 0 (x = 266, row 0 -> value 0).
    x = torch.arange(width)
    expected = ((x - 10) % 256).float()
    read = (value[0, 0] * 0.001 - 0.001) / 1.0  # numerator DS_L * DS_R + eps over eps
    assert torch.allclose(read[0], expected, atol=1e-3)
    assert torch.allclose(read[1], expected + width, atol=1e-3)
    exact = C.dsm(cost, disp, torch.ones_like(ds), ds)
    assert torch.allclose((exact[0, 0, 0] - 1) * 0.001, (x - 10).clamp(min=0).float(), atol=1e-3)
    # Past the row's end, a narrow image reads on into the next row, then clamps.
    narrow = C.dsm(torch.zeros(1, 6, 2, 4), torch.full((1, 1, 2, 4), 5.0),
                   torch.ones(1, 1, 2, 4), torch.arange(8.0).view(1, 1, 2, 4), index="uchar")
    # x = 0..3, x - 5 mod 256 = 251..254: flat 251.. past 7 -> clamped to 7.
    assert torch.allclose((narrow - 0.001) / 1000 * 1, torch.full((1, 1, 2, 4), 7.0), atol=1e-2)


def test_top_share_first_takes_floor_share_plus_one_in_raster_order():
    tied = grid([5, 5, 5, 5, 0])  # k = floor(5 * 0.4) + 1 = 3 of the four tied 5s
    assert top_share(tied, 0.4, ties="first").tolist() == [[[[True, True, True, False, False]]]]
    mixed = grid([3, 1, 3, 3, 2])  # k = 3: the three 3s
    assert top_share(mixed, 0.4, ties="first").tolist() == [[[[True, False, True, True, False]]]]
    cut = grid([1, 3, 2, 3, 3, 0])  # k = floor(2.4) + 1 = 3: 3, 3, 3
    assert top_share(cut, 0.4, ties="first")[0, 0, 0].tolist() == [False, True, False, True,
                                                                   True, False]
    assert top_share(grid([2, 2, 2, 2, 2, 2, 2, 2, 2, 2]), 0.25, ties="first").sum() == 3


# -- the WILD selection -------------------------------------------------------------------------
def test_top_share_marks_the_top_per_image_with_ties():
    values = torch.stack([torch.arange(10.0), -torch.arange(10.0)]).view(2, 1, 2, 5)
    marked = top_share(values, 0.4)  # k = 4 of 10 per image
    assert marked[0].flatten().tolist() == [False] * 6 + [True] * 4
    assert marked[1].flatten().tolist() == [True] * 4 + [False] * 6
    tied = grid([5, 5, 5, 1, 0])
    assert top_share(tied, 0.4).tolist() == [[[[True, True, True, False, False]]]]  # ties in
    assert top_share(tied, 1.0).all()


def test_wild_selection_intersects_top_share_and_flags():
    # APKR with window 1 is the peak ratio; its top 40% of the 15 pixels (k = 6):
    # 401 (0,2), 7.93 (1,4), 4.96 x 3 (0,1) (1,2) (2,4), 2.990 (1,1); next 2.980 (0,3), (1,3).
    # UC (test above) removes (0,1); d1 != 0 everywhere there.
    wild = WILD(measures=("apkr", "uc"), apkr_window=1, **REVLIGHT)
    mask = wild(Matching(D1, None, VOLUME), LEFT, RIGHT, None)
    expected = torch.zeros(1, 1, 3, 5, dtype=torch.bool)
    for y, x in [(0, 2), (1, 4), (1, 2), (2, 4), (1, 1)]:
        expected[0, 0, y, x] = True
    assert mask.dtype == torch.bool and torch.equal(mask, expected)


def test_wild_drops_zero_disparity():
    mask = WILD(measures=("apkr",), top=1.0)(Matching(D1, None, VOLUME), LEFT, RIGHT, None)
    assert torch.equal(mask, D1 != 0)


def test_wild_all_seven_measures_on_the_hand_volume():
    matching = winner_take_all(VOLUME)
    matcher = SelfMatcher(DS_LEFT, DS_RIGHT)
    wild = WILD(top=0.4, med_window=3, da_window=3, ds_window=3, apkr_window=1, **REVLIGHT)
    maps = wild.confidences(matching, LEFT, RIGHT, matcher)
    assert list(maps) == ["da", "ds", "lrc", "apkr", "dsm", "uc", "med"]
    assert matcher.radii == [1, 1]  # max_disp // 2 with max_disp = 3, for each image
    assert torch.allclose(maps["dsm"], C.dsm(VOLUME, D1, DS_LEFT, DS_RIGHT))
    mask = wild(matching, LEFT, RIGHT, matcher)
    expected = D1 != 0
    for name, values in maps.items():
        expected &= values > 0.5 if name in ("lrc", "uc", "med") else top_share(values, 0.4)
    assert torch.equal(mask, expected)
    assert revlight.build("filter", "wild", measures=["da", "uc"], top=0.5).top == 0.5


def test_wild_errors_name_the_problem():
    with pytest.raises(ValueError, match=r"unknown WILD measure\(s\) 'pkr'; known: da, ds, lrc"):
        WILD(measures=("da", "pkr"))
    with pytest.raises(ValueError, match="top"):
        WILD(top=0.0)
    with pytest.raises(ValueError, match="da_window"):
        WILD(da_window=10)

    class OpenCVSGBM:
        pass

    no_cost = Matching(D1, D1, None)
    message = "filter 'wild' needs a cost volume; OpenCVSGBM gives none"
    with pytest.raises(ValueError, match=message):
        WILD()(no_cost, LEFT, RIGHT, OpenCVSGBM())
    with pytest.raises(ValueError, match="'dsm' needs matcher.self_cost_min"):
        WILD()(winner_take_all(VOLUME), LEFT, RIGHT, OpenCVSGBM())
    with pytest.raises(ValueError, match="'lrc' needs the right-view disparity"):
        WILD(measures=("lrc",))(Matching(D1, None, VOLUME), LEFT, RIGHT, None)
    # Without dsm the matcher needs nothing more than its matching.
    WILD(measures=("da", "ds", "lrc", "apkr", "uc", "med"))(winner_take_all(VOLUME), LEFT, RIGHT,
                                                            OpenCVSGBM())


def shifted_pair(shift, height=24, width=64, seed=0):
    g = torch.Generator().manual_seed(seed)
    texture = torch.rand(1, 3, height, width + shift, generator=g)
    return texture[..., :width].contiguous(), texture[..., shift:shift + width].contiguous()


def test_wild_on_block_matching():
    pytest.importorskip("revlight.matching.bm")
    matcher = revlight.build("matcher", "bm", max_disp=16)
    left, right = shifted_pair(5)
    matching = matcher(left, right)
    measures = ("da", "ds", "lrc", "apkr", "uc", "med")
    if callable(getattr(matcher, "self_cost_min", None)):
        measures += ("dsm",)
    mask = WILD(measures=measures)(matching, left, right, matcher)
    assert mask.shape == (1, 1, 24, 64) and mask.any()
    assert (matching.disparity[mask] == 5).float().mean() > 0.95


# -- hole filling -------------------------------------------------------------------------------
def test_occluded_gap_takes_the_background():
    disparity = grid([20, 20, 0, 0, 0, 5, 5])
    assert fill_holes(disparity, disparity > 0).tolist() == [[[[20, 20, 5, 5, 5, 5, 5]]]]


def test_occlusion_or_mismatch_from_the_right_view():
    # Centre hole with left 4, right 10 and 8 in the six other directions.
    disparity = grid([8, 8, 8], [4, 1, 10], [8, 8, 8])  # the hole's raw d_L = 1 -> right x = 0
    mask = torch.ones(1, 1, 3, 3, dtype=torch.bool)
    mask[0, 0, 1, 1] = False
    # No right view: an occlusion, the lower of left and right: 4.
    assert fill_holes(disparity, mask)[0, 0, 1, 1].item() == 4
    # d_R(0) = 1, not above d_L + 1: a mismatch, the median of [4, 8 x 6, 10] -> 8.
    right = torch.ones(1, 1, 3, 3)
    assert fill_holes(disparity, mask, right)[0, 0, 1, 1].item() == 8
    # d_R(0) = 5 > 1 + 1: the right view sees something nearer there, an occlusion -> 4.
    right[0, 0, 1, 0] = 5
    assert fill_holes(disparity, mask, right)[0, 0, 1, 1].item() == 4


def test_mismatch_hole_in_a_constant_region():
    disparity = torch.full((1, 1, 5, 12), 7.0)
    mask = torch.ones_like(disparity, dtype=torch.bool)
    mask[0, 0, 1:4, 8:11] = False  # a 3 x 3 hole, consistent right view: mismatches
    filled = fill_holes(disparity, mask, torch.full_like(disparity, 7.0))
    assert torch.equal(filled, disparity)


def test_fill_is_dense_and_keeps_valid_pixels():
    g = torch.Generator().manual_seed(0)
    disparity = torch.rand(2, 1, 20, 30, generator=g) * 40 + 1
    mask = torch.rand(2, 1, 20, 30, generator=g) < 0.05
    filled = fill_holes(disparity, mask, torch.rand(2, 1, 20, 30, generator=g) * 40)
    assert (filled > 0).all() and torch.equal(filled[mask], disparity[mask])
    # One valid pixel a knight's move from others: filled through its row, then the columns.
    lone = torch.zeros(1, 1, 3, 3)
    lone[0, 0, 0, 1] = 3
    assert torch.equal(fill_holes(lone, lone > 0), torch.full((1, 1, 3, 3), 3.0))
    # No valid pixel at all: zeros.
    assert torch.equal(fill_holes(lone, torch.zeros_like(lone, dtype=torch.bool)),
                       torch.zeros_like(lone))


@pytest.mark.cuda
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_filters_on_cuda_match_cpu():
    matching = winner_take_all(VOLUME)
    cuda = Matching(*(t.cuda() for t in (matching.disparity, matching.disparity_right,
                                         matching.cost)))
    ds_l, ds_r = DS_LEFT.cuda(), DS_RIGHT.cuda()
    left, right = LEFT.cuda(), RIGHT.cuda()

    class CudaSelf:
        def self_cost_min(self, image, radius):
            return ds_l if image is left else ds_r

    wild = WILD(med_window=3, da_window=3, ds_window=3, apkr_window=3)
    cpu_maps = wild.confidences(matching, LEFT, RIGHT, SelfMatcher(DS_LEFT, DS_RIGHT))
    for name, values in wild.confidences(cuda, left, right, CudaSelf()).items():
        assert values.is_cuda and torch.allclose(values.cpu(), cpu_maps[name]), name
    mask = wild(cuda, left, right, CudaSelf())
    assert mask.is_cuda
    filled = fill_holes(cuda.disparity, mask, cuda.disparity_right)
    assert torch.equal(filled.cpu(), fill_holes(matching.disparity, mask.cpu(),
                                                matching.disparity_right))


def test_apkr_compiled_kernel_gives_the_eager_sums():
    g = torch.Generator().manual_seed(4)
    cost = torch.rand(2, 6, 11, 13, generator=g)
    c1 = torch.randint(0, 6, (2, 1, 11, 13), generator=g)
    c2 = torch.randint(0, 6, (2, 1, 11, 13), generator=g)
    eager = C.apkr_at_centre(cost, c1, c2, window=5, compile=False, native=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        compiled = C.apkr_at_centre(cost, c1, c2, window=5, compile=True, native=False)
    if C._compile_failed:
        pytest.skip(f"torch.compile does not work here: {[str(w.message) for w in caught]}")
    torch.testing.assert_close(compiled, eager, rtol=1e-5, atol=1e-5)
    with pytest.raises(ValueError, match="compile must be"):
        C.apkr_at_centre(cost, c1, c2, window=5, compile="yes")
