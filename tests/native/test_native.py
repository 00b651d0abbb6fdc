"""revlight.native: the C kernels compute what the torch code computes, and fall back to it."""

from __future__ import annotations

import math
import pickle
import warnings

import numpy as np

import pytest
import torch

from helpers import skip_without_native
from revlight import native
from revlight.filters import confidence as C
from revlight.filters.wild import WILD
from revlight.matching.base import Matching, fast_winner_take_all, winner_take_all
from revlight.matching.bm import BlockMatcher
from revlight.matching.census import census_cost_volume, census_transform
from revlight.matching.sgm import SGM, aggregate, median3x3_valid, pixel_costs, subpixel_refine

pytestmark = pytest.mark.usefixtures("kernels")


@pytest.fixture
def kernels():
    skip_without_native(True)


def codes(seed: int, shape: tuple[int, ...]) -> torch.Tensor:
    """Random 24-bit census codes, with the runs of equal codes real images have."""
    g = torch.Generator().manual_seed(seed)
    raw = torch.randint(0, 1 << 24, shape, generator=g, dtype=torch.int32)
    return torch.where(torch.rand(shape, generator=g) < 0.3, raw.roll(1, -1), raw)


def integer_volume(seed: int, shape: tuple[int, ...], levels: int = 4) -> torch.Tensor:
    """A volume of few levels (ties and plateaus everywhere), +inf on x - d < 0."""
    g = torch.Generator().manual_seed(seed)
    cost = torch.randint(0, levels, shape, generator=g).float()
    d = torch.arange(shape[1]).view(1, -1, 1, 1)
    x = torch.arange(shape[3]).view(1, 1, 1, -1)
    return cost.masked_fill(x < d, math.inf)


@pytest.mark.parametrize("window", [3, 5])
@pytest.mark.parametrize("size", [(2, 9, 14), (1, 3, 4)], ids=["image", "smaller-than-window"])
def test_census_equals_the_torch_transform(window, size):
    g = torch.Generator().manual_seed(window)
    grey = torch.randint(0, 4, (size[0], 1, *size[1:]), generator=g).float()  # many ties
    for inclusive in (False, True):
        for zero_border in (False, True):
            expected = census_transform(grey, window, inclusive, zero_border, native=False)
            got = census_transform(grey, window, inclusive, zero_border, native=True)
            assert torch.equal(got, expected), (inclusive, zero_border)


@pytest.mark.parametrize("block", [1, 3, 5])
@pytest.mark.parametrize("size", [(2, 7, 9, 12), (1, 4, 3, 6), (1, 6, 6, 2)],
                         ids=["wide", "narrow", "more-candidates-than-columns"])
def test_census_volume_equals_the_torch_volume(block, size):
    batch, ncand, height, width = size
    left, right = codes(1, (batch, 1, height, width)), codes(2, (batch, 1, height, width))
    expected = census_cost_volume(left, right, ncand - 1, block, "authors", 1 / 600)
    got = native.census_volume(left, right, ncand, block, 1 / 600)
    assert got.is_contiguous() and torch.equal(got, expected)


@pytest.mark.parametrize("width", [3, 11, 40])
def test_census_self_min_equals_the_torch_self_matching(width):
    g = torch.Generator().manual_seed(width)
    image = torch.rand(2, 3, 9, width, generator=g)
    image[:, :, :, width // 2:] = image[:, :, :, :width - width // 2]  # repeated texture
    for radius in (1, 4, 2 * width):
        expected = BlockMatcher(max_disp=8, native=False).self_cost_min(image, radius)
        got = BlockMatcher(max_disp=8, native=True).self_cost_min(image, radius)
        assert torch.equal(got, expected), radius


@pytest.mark.parametrize("holder", ["view", "numpy", "storage", "detach"])
def test_buffers_reuse_a_volume_only_once_nothing_holds_it(holder):
    shape = (1, 3, 4, 5)
    buffers = native.Buffers()
    first = buffers.empty(shape)
    address = first.data_ptr()
    del first
    again = buffers.empty(shape)  # nothing holds the first: its memory again
    assert again.data_ptr() == address
    kept = {"view": lambda t: t[0, 1:], "numpy": lambda t: t.numpy(),
            "storage": lambda t: t.untyped_storage(), "detach": lambda t: t.detach()}[holder](again)
    del again
    other = buffers.empty(shape)  # something made from it is alive: other memory
    assert other.data_ptr() != address
    del other, kept
    assert buffers.empty(shape).data_ptr() == address  # the oldest free one
    assert buffers.empty((2, 3, 4, 5)).shape == (2, 3, 4, 5)  # another shape: fresh


def test_buffers_keep_two_and_copies_keep_none():
    buffers = native.Buffers()
    a, b = buffers.empty((2, 2)), buffers.empty((2, 2))
    c = buffers.empty((2, 2))  # a, b alive: a third, kept in place of the oldest (a)
    addresses = {a.data_ptr(), b.data_ptr(), c.data_ptr()}
    assert len(addresses) == 3
    del b
    assert buffers.empty((2, 2)).data_ptr() not in (a.data_ptr(), c.data_ptr())
    copy = pickle.loads(pickle.dumps(buffers))
    assert copy.keep == 2 and copy._kept == []


def test_block_matcher_volumes_stay_the_same_when_their_memory_is_reused():
    g = torch.Generator().manual_seed(3)
    left, right = torch.rand(1, 3, 12, 30, generator=g), torch.rand(1, 3, 12, 30, generator=g)
    matcher = BlockMatcher(max_disp=6, native=True)
    held = matcher.cost_volume(left, right)
    copy = held.clone()
    for _ in range(3):  # the held volume is never written; the others share memory
        other = matcher.cost_volume(right, left)
        assert other.data_ptr() != held.data_ptr()
        del other
    assert torch.equal(held, copy)
    torch.testing.assert_close(matcher.cost_volume(left, right), copy, rtol=0, atol=0)


def test_winner_take_all_equals_the_shared_one_with_ties_inf_and_nan():
    cost = integer_volume(3, (2, 6, 5, 9))
    cost[0, :, 0, 0] = math.inf  # nothing finite: 0
    cost[1, 2, 3, 4] = math.nan  # NaN counts as +inf
    expected = winner_take_all(cost)
    left, right = native.winner_take_all(cost)
    assert torch.equal(left, expected.disparity)
    assert torch.equal(right, expected.disparity_right)
    wide = integer_volume(4, (1, 12, 3, 7))  # candidates beyond the image width
    # Rows in several bands of native.ROW_BAND, the last one short, split over threads.
    tall = integer_volume(5, (1, 7, 2 * native.ROW_BAND + 5, 13))
    for volume in (wide, tall):
        expected = fast_winner_take_all(volume)
        left, right = native.winner_take_all(volume)
        assert torch.equal(left, expected.disparity)
        assert torch.equal(right, expected.disparity_right)


@pytest.mark.parametrize("height", [6, 2 * native.ROW_BAND + 3])
@pytest.mark.parametrize("ncand", [2, 3, 9])
def test_second_minimum_index_equals_the_torch_scan(ncand, height):
    cost = integer_volume(ncand, (2, ncand, height, 11), levels=3)
    g = torch.Generator().manual_seed(5)
    # Any disparity, not only the winner: the own candidate is an input.
    disp = torch.randint(0, ncand, (2, 1, height, 11), generator=g).float()
    expected = C.second_minimum_index(cost, disp, native=False)
    assert torch.equal(C.second_minimum_index(cost, disp, native=True), expected)
    assert torch.equal(native.second_minimum_index(cost, disp.long()), expected)


@pytest.mark.parametrize("size", [(13, 30), (75, 41)], ids=["one-tile-high", "tiles"])
@pytest.mark.parametrize("window", [1, 5, 25])
def test_apkr_window_sums_equal_the_torch_sums(window, size):
    g = torch.Generator().manual_seed(window)
    cost = torch.rand(2, 7, *size, generator=g)
    c1 = torch.randint(0, 7, (2, 1, *size), generator=g)
    c2 = torch.randint(0, 7, (2, 1, *size), generator=g)
    expected = C.apkr_at_centre(cost, c1, c2, window, compile=False, native=False)
    got = C.apkr_at_centre(cost, c1, c2, window, native=True)
    torch.testing.assert_close(got, expected, rtol=1e-5, atol=1e-5)


def disparity_map(seed: int, shape=(2, 1, 17, 23)) -> torch.Tensor:
    """Disparities with plateaus, half-pixel values and a few negative ones."""
    g = torch.Generator().manual_seed(seed)
    d = torch.randint(-1, 6, shape, generator=g).float()
    d = torch.where(torch.rand(shape, generator=g) < 0.2, d + 0.5, d)
    return torch.where(torch.rand(shape, generator=g) < 0.5, d.roll(1, -1), d)


@pytest.mark.parametrize("window", [1, 3, 11, 41])
def test_da_ds_med_equal_the_torch_measures(window):
    disp = disparity_map(window)
    for fn in (C.disparity_agreement, C.disparity_scattering):
        assert torch.equal(fn(disp, window, native=True), fn(disp, window, native=False)), fn
    for border in ("valid", "replicate"):
        for tolerance in (0.0, 1.0):
            expected = C.median_consistency(disp, window, tolerance, border, native=False)
            got = C.median_consistency(disp, window, tolerance, border, native=True)
            assert torch.equal(got, expected), (border, tolerance)


def test_bm_and_wild_give_the_torch_results_on_a_scene():
    from revlight.data.synth import render_frame

    frame = render_frame(7, height=48, width=96)
    left = torch.from_numpy(frame["left"]).permute(2, 0, 1)[None]
    right = torch.from_numpy(frame["right"]).permute(2, 0, 1)[None]
    results = {}
    for flag in (False, True):
        matcher = BlockMatcher(max_disp=32, native=flag)
        matching = matcher(left, right)
        mask = WILD(native=flag)(matching, left, right, matcher)
        results[flag] = (matching, mask)
    (m0, k0), (m1, k1) = results[False], results[True]
    assert torch.equal(m1.cost, m0.cost)
    assert torch.equal(m1.disparity, m0.disparity)
    assert torch.equal(m1.disparity_right, m0.disparity_right)
    assert 0 < int(k0.sum()) and torch.equal(k1, k0)


def test_valid_edges_keep_the_torch_volume_and_use_the_native_winners():
    image = torch.rand(1, 3, 10, 20, generator=torch.Generator().manual_seed(6))
    ours = BlockMatcher(max_disp=6, edges="valid", native=True)(image, image.roll(2, -1))
    torch_only = BlockMatcher(max_disp=6, edges="valid", native=False)(image, image.roll(2, -1))
    assert torch.isinf(ours.cost).any()  # the "valid" volume: +inf for x - d < 0
    assert torch.equal(ours.cost, torch_only.cost)
    assert torch.equal(ours.disparity, torch_only.disparity)
    assert torch.equal(ours.disparity_right, torch_only.disparity_right)


# -- SGM ------------------------------------------------------------------------------------
def sgm_costs(seed: int, shape: tuple[int, ...]) -> torch.Tensor:
    """Random integer pixel costs B x H x W x N, as census Hamming distances (0..24)."""
    return torch.randint(0, 25, shape, generator=torch.Generator().manual_seed(seed)).float()


@pytest.mark.parametrize("paths", [4, 8])
@pytest.mark.parametrize("shape", [(2, 7, 11, 5), (2, 13, 5, 9), (1, 1, 9, 4), (2, 6, 1, 3),
                                   (1, 5, 3, 1)],
                         ids=["wide", "tall", "one-row", "one-column", "one-candidate"])
def test_sgm_aggregation_equals_the_torch_scans(paths, shape):
    cost = sgm_costs(paths + shape[1], shape)
    for mask in (False, True):
        expected = aggregate(cost, paths, 3.0, 10.0, native=False, mask_impossible=mask)
        got = aggregate(cost, paths, 3.0, 10.0, native=True, mask_impossible=mask)
        assert got.is_contiguous() and torch.equal(got, expected), mask  # bit for bit
    # The adaptive P2 and penalties that are not integers: the same float32 steps, only the
    # directions' sums in another order.
    grey = torch.rand(shape[:3], generator=torch.Generator().manual_seed(1))
    for p1, p2, image in ((3.0, 40.0, grey), (2.7, 13.1, None), (1.3, 31.7, grey)):
        expected = aggregate(cost, paths, p1, p2, image, native=False)
        got = aggregate(cost, paths, p1, p2, image, native=True)
        torch.testing.assert_close(got, expected, rtol=1e-6, atol=0)


def test_sgm_aggregation_does_not_depend_on_the_threads():
    """Both passes on one thread, or at once on two (each row stored by the first there and
    added to by the second): the same sums, bit for bit, also where floats round."""
    cost = sgm_costs(5, (3, 31, 45, 17)) * 0.37
    grey = torch.rand(3, 31, 45, generator=torch.Generator().manual_seed(2))
    threads = torch.get_num_threads()
    results = []
    try:
        for n in (1, 2, 3):
            torch.set_num_threads(n)
            results.append(aggregate(cost, 8, 2.3, 17.9, grey, native=True))
    finally:
        torch.set_num_threads(threads)
    assert all(torch.equal(r, results[0]) for r in results[1:])


@pytest.mark.parametrize("shape", [(2, 7, 16), (1, 5, 6)], ids=["wide", "narrower-than-D"])
def test_sgm_census_aggregation_equals_pixel_costs_then_aggregate(shape):
    left, right = codes(3, (shape[0], 1, *shape[1:])), codes(4, (shape[0], 1, *shape[1:]))
    max_disp, impossible = 9, 1500.0
    pixel = pixel_costs(left, right, max_disp, 1, impossible)
    for paths in (4, 8):
        expected = aggregate(pixel, paths, 8.0, 48.0, native=False, mask_impossible=True)
        got = native.sgm_census_aggregate(left, right, max_disp + 1, impossible, paths, 8.0,
                                          48.0, mask=True)
        assert torch.equal(got, expected), paths
    # A bound below some distances: min(distance, impossible), as the torch clamp.
    pixel = pixel_costs(left, right, max_disp, 1, 11.0)
    expected = aggregate(pixel, 8, 1.0, 4.0, native=False)
    assert torch.equal(native.sgm_census_aggregate(left, right, max_disp + 1, 11.0, 8, 1.0,
                                                   4.0), expected)


def test_sgm_winner_take_all_equals_the_shared_one_with_ties_inf_and_nan():
    cost = integer_volume(7, (2, 9, 5, 11)).permute(0, 2, 3, 1).contiguous().permute(0, 3, 1, 2)
    cost[0, :, 0, 0] = math.inf  # nothing finite: 0
    cost[1, 2, 3, 4] = math.nan  # NaN counts as +inf
    cost[1, :, 4, 8] = -math.nan
    expected = winner_take_all(cost)
    left, right = native.winner_take_all_last(cost)
    assert torch.equal(left, expected.disparity)
    assert torch.equal(right, expected.disparity_right)
    narrow = integer_volume(8, (1, 7, 3, 4))  # more candidates than columns, any layout
    left, right = native.winner_take_all_last(narrow)
    assert torch.equal(left, winner_take_all(narrow).disparity)
    assert torch.equal(right, winner_take_all(narrow).disparity_right)


def test_sgm_subpixel_and_median_equal_the_torch_code():
    g = torch.Generator().manual_seed(9)
    cost = integer_volume(9, (2, 8, 6, 13), levels=7) * 0.37
    for volume in (cost, cost.permute(0, 2, 3, 1).contiguous().permute(0, 3, 1, 2)):
        matching = winner_take_all(volume)
        for view, disparity in (("left", matching.disparity),
                                ("right", matching.disparity_right)):
            jitter = (torch.rand(disparity.shape, generator=g) - 0.5) * 0.9
            for d in (disparity, disparity + jitter):  # integers, and near them
                expected = subpixel_refine(volume, d, view, native=False)
                got = subpixel_refine(volume, d, view, native=True)
                assert torch.equal(got, expected), view
    disparity = torch.randint(-1, 6, (2, 1, 7, 9), generator=g).float()
    disparity[disparity == 5] = math.nan  # invalid, as 0 and -1
    disparity[0, 0, 0, :2] = torch.tensor([2.5, 3.25])
    for d in (disparity, disparity[..., :1, :1], disparity[..., :2, :]):
        assert torch.equal(median3x3_valid(d, native=True), median3x3_valid(d, native=False))


@pytest.mark.parametrize("options", [{}, {"paths": 4}, {"block": 3, "p1": 24, "p2": 160},
                                     {"census_window": 3, "max_disp": 40}],
                         ids=["defaults", "4-paths", "block-3", "census-3-wider-than-image"])
def test_sgm_gives_the_torch_results_on_a_scene(options):
    from revlight.data.synth import render_frame

    frame = render_frame(7, height=40, width=36)
    left = torch.from_numpy(frame["left"]).permute(2, 0, 1)[None]
    right = torch.from_numpy(frame["right"]).permute(2, 0, 1)[None]
    left, right = torch.cat([left, left.flip(-2)]), torch.cat([right, right.flip(-2)])
    options = {"max_disp": 24, **options}
    torch_only = SGM(**options, native=False)(left, right)
    ours = SGM(**options, native=True)(left, right)
    assert torch.equal(ours.cost, torch_only.cost)
    assert torch.equal(ours.disparity, torch_only.disparity)
    assert torch.equal(ours.disparity_right, torch_only.disparity_right)


def test_sgm_with_the_adaptive_p2_gives_the_torch_volume_up_to_rounding():
    from revlight.data.synth import render_frame

    frame = render_frame(8, height=32, width=64)
    left = torch.from_numpy(frame["left"]).permute(2, 0, 1)[None]
    right = torch.from_numpy(frame["right"]).permute(2, 0, 1)[None]
    torch_only = SGM(max_disp=16, adaptive_p2=True, native=False).cost_volume(left, right)
    ours = SGM(max_disp=16, adaptive_p2=True, native=True).cost_volume(left, right)
    assert torch.equal(torch.isinf(ours), torch.isinf(torch_only))
    finite = torch.isfinite(torch_only)
    torch.testing.assert_close(ours[finite], torch_only[finite], rtol=1e-6, atol=0)


def test_use_is_false_off_the_cpu_and_for_false():
    meta = torch.empty(1, 1, 2, 2, device="meta")
    assert native.use("auto", torch.zeros(1)) is True
    assert native.use(False, torch.zeros(1)) is False
    assert native.use("auto", meta) is False
    with pytest.raises(RuntimeError, match="needs CPU tensors"):
        native.use(True, meta)
    for bad in ("yes", 1, None):
        with pytest.raises(ValueError, match="native must be true, false or 'auto'"):
            native.check_native(bad)
    with pytest.raises(ValueError, match="native must be"):
        BlockMatcher(native="on")
    with pytest.raises(ValueError, match="native must be"):
        WILD(native="on")
    with pytest.raises(ValueError, match="native must be"):
        SGM(native="on")


@pytest.fixture
def fresh(monkeypatch, tmp_path):
    """A process state with no kernels loaded yet and an empty cache."""
    monkeypatch.setattr(native, "_library", None)
    monkeypatch.setattr(native, "_failure", None)
    monkeypatch.setenv("REVLIGHT_NATIVE_CACHE", str(tmp_path))
    return tmp_path


def test_a_failing_compiler_falls_back_to_torch_with_one_warning(fresh, monkeypatch):
    monkeypatch.setenv("CC", "false")
    with pytest.warns(RuntimeWarning, match="native kernels are unavailable.*failed"):
        assert native.use("auto", torch.zeros(1)) is False
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert native.use("auto", torch.zeros(1)) is False  # warned once
    with pytest.raises(RuntimeError, match="native=true but the native kernels are unavailable"):
        native.use(True, torch.zeros(1))
    image = torch.rand(1, 3, 8, 16, generator=torch.Generator().manual_seed(8))
    matching = BlockMatcher(max_disp=4)(image, image)  # the torch code, same answer
    assert isinstance(matching, Matching) and torch.equal(
        matching.disparity, torch.zeros_like(matching.disparity))
    matching = SGM(max_disp=4, subpixel=False)(image, image)
    assert torch.equal(matching.disparity, torch.zeros_like(matching.disparity))
    with pytest.raises(RuntimeError, match="native=true but the native kernels are unavailable"):
        SGM(max_disp=4, native=True)(image, image)


def test_no_compiler_says_so(fresh, monkeypatch):
    monkeypatch.setattr(native, "_compiler", lambda: None)
    assert native.library() is None
    assert "no C compiler" in native.failure()


def test_the_library_is_compiled_once_into_the_cache(fresh):
    assert native.library() is not None
    built = list(fresh.glob("kernels-*.so"))
    assert len(built) == 1
    stamp = built[0].stat().st_mtime_ns
    native._library = None  # a new process: loads the cached file, compiles nothing
    assert native.library() is not None
    assert list(fresh.glob("*")) == built and built[0].stat().st_mtime_ns == stamp


def test_the_configs_pass_native_through(tmp_path):
    import revlight
    from omegaconf import OmegaConf

    cfg = revlight.compose(["matcher.native=false", "filter.native=false",
                            f"output_dir={tmp_path}"])
    built = {}
    for kind in ("matcher", "filter"):
        params = OmegaConf.to_container(cfg[kind], resolve=True)
        built[kind] = revlight.build(kind, params.pop("name"), **params)
        assert built[kind].native is False
    default = revlight.compose([f"output_dir={tmp_path}"])
    assert default.matcher.native == "auto" and default.filter.native == "auto"
    for value, expected in (("false", False), ("auto", "auto")):
        cfg = revlight.compose(["matcher=sgm", f"matcher.native={value}",
                                f"output_dir={tmp_path}"])
        params = OmegaConf.to_container(cfg.matcher, resolve=True)
        assert revlight.build("matcher", params.pop("name"), **params).native == expected


def test_the_pool_threads_start_no_thread_team_of_their_own():
    """The kernels' pool threads run no torch op: one that parallelises there starts a second
    OpenMP team, and the main thread's torch work then runs slower for the rest of the
    process (a pipeline's MCN and stereo trainings after its BM/W proxies)."""
    import os
    import subprocess
    import sys
    import textwrap

    script = textwrap.dedent("""
        import os, torch
        torch.set_num_threads(2)
        from revlight.filters.wild import WILD
        from revlight.matching.bm import BlockMatcher
        from revlight.matching.sgm import SGM
        def threads():
            return len(os.listdir("/proc/self/task"))
        (torch.rand(512, 512) @ torch.rand(512, 512)).sum()  # the main thread's team
        before = threads()
        g = torch.Generator().manual_seed(0)
        left, right = torch.rand(1, 3, 128, 384, generator=g), torch.rand(1, 3, 128, 384, generator=g)
        bm = BlockMatcher(max_disp=16, native=True)
        matching = bm(left, right)
        WILD(native=True)(matching, left, right, bm)
        SGM(max_disp=16, native=True)(left, right)
        (torch.rand(512, 512) @ torch.rand(512, 512)).sum()
        print(threads() - before)
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          check=True, env={**os.environ, "OMP_NUM_THREADS": "2"})
    assert int(done.stdout.split()[-1]) == 1  # the pool's one thread, nothing more


@pytest.mark.parametrize("layout", ["channels-first", "channels-last"])
@pytest.mark.parametrize("shape,shifts", [((2, 5, 3, 11), 4), ((1, 3, 2, 4), 6)],
                         ids=["wide", "shifts-beyond-the-width"])
def test_correlation_equals_the_torch_one_with_its_gradients(shape, shifts, layout):
    from revlight.completion.monoresmatch import correlation_1d

    g = torch.Generator().manual_seed(shape[-1])
    fmt = torch.channels_last if layout == "channels-last" else torch.contiguous_format
    left, right = (torch.randn(shape, generator=g).contiguous(memory_format=fmt)
                   for _ in range(2))
    # the output's gradient in the layout a network of this layout hands back
    grad = torch.randn(shape[0], 2 * shifts + 1, *shape[2:], generator=g).contiguous(
        memory_format=fmt)
    results = []
    for native_on in (False, True):
        a, b = left.clone().requires_grad_(), right.clone().requires_grad_()
        out = correlation_1d(a, b, shifts, native=native_on)
        out.backward(grad)
        results.append((out, a.grad, b.grad))
    (expected, *grads), (got, *native_grads) = results
    torch.testing.assert_close(got, expected, rtol=1e-6, atol=1e-6)
    assert got.is_contiguous(memory_format=fmt)  # the next convolution reads it as it is
    for a, b in zip(native_grads, grads):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("width", [1, 2, 9, 33])
def test_warp_equals_the_torch_one_with_its_gradients(width):
    from revlight.completion.monoresmatch import sample_horizontal

    g = torch.Generator().manual_seed(4)
    features = torch.randn(2, 5, 4, width, generator=g).contiguous(
        memory_format=torch.channels_last)
    offset = (torch.rand(2, 1, 4, width, generator=g) - 0.5) * 2.4 * width
    offset[0, 0, 0, 0] = width - 1  # the last column exactly
    offset[0, 0, 1] = -torch.arange(width).float()  # column 0 exactly
    offset[1, 0, 0] = 0.5 - torch.arange(width).float()  # just inside, every pixel
    expected = sample_horizontal(features, offset, native=False)
    with torch.no_grad():  # inference
        got = sample_horizontal(features, offset, native=True)
    assert torch.equal(got, expected)
    assert got.is_contiguous(memory_format=torch.channels_last)
    upstream = torch.randn(2, 5, 4, width, generator=g)
    results = []
    for native_on in (False, True):  # training
        f, o = features.clone().requires_grad_(), offset.clone().requires_grad_()
        out = sample_horizontal(f, o, native=native_on)
        (out * upstream).sum().backward()
        results.append((out.detach(), f.grad, o.grad))
    (expected, *grads), (got, *native_grads) = results
    assert torch.equal(got, expected)
    assert native_grads[0].is_contiguous(memory_format=torch.channels_last)
    for a, b in zip(native_grads, grads):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)


def test_correlation_backward_reads_a_channels_last_gradient_as_a_channels_first_one():
    g = torch.Generator().manual_seed(6)
    left, right = torch.randn(2, 5, 3, 11, generator=g), torch.randn(2, 5, 3, 11, generator=g)
    grad = torch.randn(2, 9, 3, 11, generator=g)
    expected = native.correlation_backward(left, right, grad, 4)
    got = native.correlation_backward(left, right,
                                      grad.contiguous(memory_format=torch.channels_last), 4)
    assert all(torch.equal(a, b) for a, b in zip(got, expected))
    # a channel slice of a channels-last tensor, as the concatenation's backward hands it
    wider = torch.randn(2, 13, 3, 11, generator=g).contiguous(memory_format=torch.channels_last)
    wider[:, 2:11] = grad
    got = native.correlation_backward(left, right, wider[:, 2:11], 4)
    assert all(torch.equal(a, b) for a, b in zip(got, expected))


def test_a_corrupt_cached_library_is_compiled_again_once(tmp_path):
    import os
    import subprocess
    import sys

    skip_without_native()
    code = ("from revlight import native\nassert native.library() is not None, native.failure()\n"
            "print('loaded')\n")
    env = {**os.environ, "REVLIGHT_NATIVE_CACHE": str(tmp_path)}
    first = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                           timeout=600)
    assert first.returncode == 0 and "loaded" in first.stdout, first.stderr
    (built,) = tmp_path.glob("kernels-*.so")
    built.write_bytes(b"not a shared library")  # cut short, or a disk that lost it
    again = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           env=env, timeout=600)
    assert again.returncode == 0 and "loaded" in again.stdout, again.stderr
    assert "do not load" in again.stderr and "compiling them again" in again.stderr
    assert built.read_bytes() != b"not a shared library"  # replaced by one that loads
