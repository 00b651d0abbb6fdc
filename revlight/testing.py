"""A test kit for component authors: synthetic data with exact ground truth, and contract checks.

A plugin's tests (or revlight's own) call the same checks the built-ins pass::

    from revlight.testing import check_matcher, stereo_pair  # stereo_pair: a pytest fixture

    def test_sad_honours_the_matcher_contract():
        check_matcher("sad", window=5)              # built by name, max_disp=24

    def test_sad_on_the_kit_scene(stereo_pair):
        matching = revlight.build("matcher", "sad", max_disp=stereo_pair.max_disp)(
            stereo_pair.left, stereo_pair.right)

Each ``check_*`` takes a built object or a registered name (built with the keyword arguments
given), runs it on small synthetic data from :mod:`revlight.data.synth`, and raises
``AssertionError`` with a message naming what is wrong; it returns what it measured. Every
check takes seconds at most: the images are 64 x 128, the disparities under 16 px.

The pytest fixtures (:func:`stereo_pair`, :func:`synth_root`, :func:`isolated_registries`)
are defined when pytest is installed. Import them into a test module or a ``conftest.py``
(``from revlight.testing import stereo_pair``), or load this module as a pytest plugin from a
top-level ``conftest.py`` (``pytest_plugins = ["revlight.testing"]``). ``import revlight``
never imports this module, nor pytest.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import math
import os
import sys
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

import revlight
from revlight import plugins
from revlight.data.batch import DISPARITY_KEYS, IMAGE_KEYS, check_batch, check_sample
from revlight.data.synth import render_frame, write_synth
from revlight.matching.base import Matcher, Matching
from revlight.registry import REGISTRIES, Registry

__all__ = [
    "DEFAULT_MAX_DISP",
    "FILTER_MIN_GAIN",
    "MATCHER_MIN_ACCURACY",
    "MATCHER_MIN_DENSITY",
    "PAIR_SEEDS",
    "PAIR_SIZE",
    "TOLERANCE",
    "StereoPair",
    "accuracy",
    "check_backbone",
    "check_completion",
    "check_dataset",
    "check_filter",
    "check_matcher",
    "make_stereo_pair",
    "make_synth_dataset",
    "restored_registries",
]
#: The pytest fixtures, defined (and in ``__all__``) when pytest is installed.
FIXTURES = ("isolated_registries", "stereo_pair", "synth_root")

#: Scenes (seeds of :func:`revlight.data.synth.render_frame`) of the kit's pair, one a frame.
PAIR_SEEDS: tuple[int, ...] = (0, 1)
#: Height and width of the kit's pair.
PAIR_SIZE: tuple[int, int] = (64, 128)
#: The largest disparity a matcher searches in the checks; the scenes' largest is 14.2 px.
DEFAULT_MAX_DISP = 24
#: A disparity within this many pixels of the ground truth counts as right.
TOLERANCE = 1.0
#: Share of a matcher's valid disparities that must be right, in each view. On the kit's
#: pair bm, sgm, opencv_sgbm and opencv_bm give 0.70-0.82; a matcher that searches the wrong
#: direction, a random volume or disparities biased by 1.5 px give 0.06-0.25.
MATCHER_MIN_ACCURACY = 0.5
#: Share of the measured pixels that must get a valid (> 0) disparity, in each view. OpenCV's
#: StereoBM, which invalidates untextured pixels, gives 0.46; dense matchers 0.6-0.9.
MATCHER_MIN_DENSITY = 0.2
#: How much more accurate (share of right disparities) the pixels a filter keeps must be than
#: all valid pixels of the matching it filters. With bm on the noisy pair: lrc +0.15,
#: wild +0.50; a random mask +0.00, an inverted lrc -0.27.
FILTER_MIN_GAIN = 0.05


# -- synthetic data ---------------------------------------------------------------------------
@functools.lru_cache(maxsize=32)
def _frame(seed: int, height: int, width: int, photometric: bool, textures: str) -> dict:
    return render_frame(seed, height, width, photometric=photometric, textures=textures)


@dataclasses.dataclass
class StereoPair:
    """A batch of rectified synthetic pairs with exact ground truth.

    Attributes:
        left, right: B x 3 x H x W float32 images in [0, 1].
        disparity: B x 1 x H x W float32 left-view disparity, exact at every pixel (> 0).
        disparity_right: B x 1 x H x W float32 right-view disparity (right x matches left
            x + d).
        noc: B x 1 x H x W bool, True where the left pixel is seen by the right camera (not
            occluded, and x - d inside the right image).
        noc_right: B x 1 x H x W bool, the same for right pixels: True where the left pixel
            at x + d lies in the image and has that disparity (within 0.5 px).
        max_disp: a search range that covers every disparity of the pair.
        seeds: the scene of each frame.
    """

    left: Tensor
    right: Tensor
    disparity: Tensor
    disparity_right: Tensor
    noc: Tensor
    noc_right: Tensor
    max_disp: int = DEFAULT_MAX_DISP
    seeds: tuple[int, ...] = PAIR_SEEDS

    @property
    def shape(self) -> tuple[int, int, int, int]:
        """B x 3 x H x W of the images."""
        return tuple(self.left.shape)  # type: ignore[return-value]

    def __len__(self) -> int:
        return self.left.shape[0]

    def to(self, device: str | torch.device) -> StereoPair:
        """The same pair with every tensor on ``device``."""
        return dataclasses.replace(self, **{
            f.name: getattr(self, f.name).to(device) for f in dataclasses.fields(self)
            if isinstance(getattr(self, f.name), Tensor)})

    def select(self, index: int | slice) -> StereoPair:
        """Frames ``index`` of the batch (an int keeps a batch of one)."""
        index = slice(index, index + 1) if isinstance(index, int) else index
        return dataclasses.replace(self, seeds=self.seeds[index], **{
            f.name: getattr(self, f.name)[index] for f in dataclasses.fields(self)
            if isinstance(getattr(self, f.name), Tensor)})


def make_stereo_pair(
    seeds: Sequence[int] = PAIR_SEEDS,
    height: int = PAIR_SIZE[0],
    width: int = PAIR_SIZE[1],
    *,
    photometric: bool = False,
    textures: str = "mixed",
    device: str | torch.device = "cpu",
) -> StereoPair:
    """Synthetic street scenes from :func:`revlight.data.synth.render_frame`, one per seed.

    Renders are cached, the tensors are new at every call (a test may change them).

    Args:
        seeds: one scene per frame of the batch.
        height, width: image size; the scenes' disparities scale with the width (under 16 px
            at 128).
        photometric: apply the per-view gain, bias and noise of the dataset (harder to match);
            the default gives the clean renderings, where a working matcher is mostly right.
        textures: ``"mixed"`` (the dataset's) or ``"rich"`` (every surface textured).
        device: where the tensors go.

    Returns:
        A :class:`StereoPair` of B = ``len(seeds)`` frames.
    """
    frames = [_frame(int(s), int(height), int(width), bool(photometric), textures) for s in seeds]
    if not frames:
        raise ValueError("make_stereo_pair needs at least one seed")

    def stack(key: str) -> Tensor:
        maps = [torch.from_numpy(np.ascontiguousarray(f[key])) for f in frames]
        if maps[0].dim() == 3:  # H x W x 3 images
            return torch.stack([m.permute(2, 0, 1) for m in maps]).contiguous()
        return torch.stack(maps)[:, None].clone()

    disparity, disparity_right = stack("disp_occ"), stack("disp_right")
    x = torch.arange(width).view(1, 1, 1, width)
    target = (x + disparity_right).round().long()
    inside = target < width
    seen = disparity.gather(3, target.clamp(max=width - 1))
    noc_right = inside & ((seen - disparity_right).abs() < 0.5)
    largest = float(disparity.max())
    pair = StereoPair(
        left=stack("left"), right=stack("right"), disparity=disparity,
        disparity_right=disparity_right, noc=stack("disp_noc") > 0, noc_right=noc_right,
        max_disp=max(DEFAULT_MAX_DISP, 8 * math.ceil((largest + 1) / 8)), seeds=tuple(seeds),
    )
    return pair.to(device)


def make_synth_dataset(
    root: str | os.PathLike,
    n_train: int = 2,
    n_test: int = 1,
    height: int = PAIR_SIZE[0],
    width: int = PAIR_SIZE[1],
    seed: int = 0,
) -> Path:
    """Write a tiny synthetic dataset under ``root`` (KITTI 2015 layout, see
    :func:`revlight.data.synth.write_synth`) and return ``root``.

    Read it with ``revlight.build("dataset", "synth", root=root, split="training",
    n_train=n_train, n_test=n_test, height=height, width=width, seed=seed)`` (the same
    parameters, or the reader renders the dataset anew), or with any KITTI 2015 reader.
    """
    return write_synth(root, n_train=n_train, n_test=n_test, seed=seed, height=height,
                       width=width, progress=False)


def accuracy(disparity: Tensor, truth: Tensor, region: Tensor,
             tolerance: float = TOLERANCE) -> tuple[float, float]:
    """How right a disparity map is over a region.

    Args:
        disparity: B x 1 x H x W, 0 = invalid.
        truth: B x 1 x H x W ground truth.
        region: B x 1 x H x W bool, the pixels measured.
        tolerance: largest error, in pixels, of a right disparity.

    Returns:
        ``(accuracy, density)``: the share of the valid (> 0) disparities in the region within
        ``tolerance`` of the truth (0 when none is valid), and the share of the region's
        pixels that have a valid disparity.
    """
    valid = region & (disparity > 0)
    right = valid & ((disparity - truth).abs() <= tolerance)
    n_valid = int(valid.sum())
    n_region = int(region.sum())
    return (int(right.sum()) / n_valid if n_valid else 0.0,
            n_valid / n_region if n_region else 0.0)


# -- registries -------------------------------------------------------------------------------
@contextlib.contextmanager
def restored_registries(forget_modules: Iterable[str] = ()) -> Iterator[dict[str, Registry]]:
    """Let a block register components and load plugins, then put everything back.

    The installed plugins are loaded first, so they are there before and after. On exit the
    registries, the list of loaded plugins, and whether plugins were loaded are restored, and
    modules imported inside the block that belong to a plugin first loaded inside it, or whose
    names start with one of ``forget_modules``, are dropped from ``sys.modules`` (fake plugin
    packages a test wrote are imported anew next time).

    Yields:
        The process's registries, kind -> :class:`revlight.registry.Registry`.
    """
    plugins.autoload()
    saved = {kind: reg.snapshot() for kind, reg in REGISTRIES.items()}
    saved_plugins = list(plugins._state.plugins)
    saved_loaded = plugins._state.loaded
    saved_modules = set(sys.modules)
    prefixes = tuple(forget_modules)
    try:
        yield REGISTRIES
    finally:
        for kind, reg in REGISTRIES.items():
            if kind in saved:
                reg.restore(saved[kind])
        loaded_here = {p.value.partition(":")[0].partition(".")[0]
                       for p in plugins._state.plugins if p not in saved_plugins}
        plugins._state.plugins[:] = saved_plugins
        plugins._state.loaded = saved_loaded
        plugins._state.loading = False
        for name in set(sys.modules) - saved_modules:
            if name.partition(".")[0] in loaded_here or (prefixes and name.startswith(prefixes)):
                del sys.modules[name]


# -- helpers of the checks --------------------------------------------------------------------
def _built(kind: str, component: Any, kwargs: dict[str, Any]) -> tuple[Any, str]:
    """The component to check and how messages name it."""
    if isinstance(component, str):
        return revlight.build(kind, component, **kwargs), f"{kind} '{component}'"
    if kwargs:
        raise TypeError(f"check_{kind} got keyword arguments {sorted(kwargs)} with a built "
                        f"{type(component).__name__}; they are for building by name")
    return component, f"{kind} {type(component).__name__}"


def _built_module(kind: str, component: Any, kwargs: dict[str, Any]) -> tuple[nn.Module, str]:
    """:func:`_built` for a network: built from a fixed seed when by name, and checked to be
    an ``nn.Module``."""
    if isinstance(component, str):
        torch.manual_seed(0)
    net, who = _built(kind, component, kwargs)
    if not isinstance(net, nn.Module):
        raise _fail(f"{who}: is a {type(net).__name__}, not a torch.nn.Module")
    return net, who


def _fail(message: str) -> AssertionError:
    return AssertionError(message)


def _run(who: str, what: str, fn: Any, *args: Any) -> Any:
    """Call ``fn(*args)``; an exception becomes an AssertionError naming the call."""
    try:
        return fn(*args)
    except AssertionError:
        raise
    except Exception as exc:
        raise _fail(f"{who}: {what} raised {type(exc).__name__}: {exc}") from exc


def _shape(tensor: Any) -> str:
    if isinstance(tensor, Tensor):
        return f"{' x '.join(map(str, tensor.shape))} {str(tensor.dtype).replace('torch.', '')}"
    return type(tensor).__name__


def _check_map(who: str, what: str, value: Any, like: Tensor, channels: int = 1,
               dtype: torch.dtype = torch.float32) -> Tensor:
    """``value`` is a B x channels x H x W tensor of ``dtype`` on ``like``'s device."""
    batch, _, height, width = like.shape
    expected = (batch, channels, height, width)
    if not isinstance(value, Tensor) or tuple(value.shape) != expected or value.dtype != dtype:
        raise _fail(f"{who}: {what} must be a {' x '.join(map(str, expected))} "
                    f"{str(dtype).replace('torch.', '')} tensor, got {_shape(value)}")
    if value.device != like.device:
        raise _fail(f"{who}: {what} is on {value.device}, its inputs on {like.device}: "
                    "outputs follow the inputs' device")
    if value.is_floating_point() and not torch.isfinite(value).all():
        bad = int((~torch.isfinite(value)).sum())
        raise _fail(f"{who}: {what} has {bad} NaN or infinite values")
    return value


def _device(device: str | torch.device | None) -> torch.device:
    return torch.device(device) if device is not None else torch.device("cpu")


# -- matcher ----------------------------------------------------------------------------------
def check_matcher(
    matcher: Matcher | str,
    /,
    *,
    max_disp: int | None = None,
    device: str | torch.device | None = None,
    right_view: bool = True,
    min_accuracy: float = MATCHER_MIN_ACCURACY,
    min_density: float = MATCHER_MIN_DENSITY,
    **kwargs: Any,
) -> dict[str, float]:
    """Check a matcher against the matcher contract, on the kit's synthetic pair.

    Checked: it is a :class:`revlight.Matcher`; ``matcher(left, right)`` on a 2 x 3 x 64 x 128
    pair returns a :class:`revlight.Matching` whose ``disparity`` and ``disparity_right`` are
    2 x 1 x 64 x 128 float32 on the inputs' device, finite, within [0, max_disp]; ``cost`` is
    None (then the class overrides ``__call__``) or the volume ``cost_volume(left, right)``,
    2 x (max_disp+1) x 64 x 128 float; the inputs are left unchanged; a frame gets the same
    disparities alone as in the batch; a pair of different sizes raises ValueError; and on
    the clean pair, in each view, at least ``min_accuracy`` of the valid disparities are within
    :data:`TOLERANCE` of the truth and at least ``min_density`` of the pixels are valid
    (non-occluded pixels, leaving out the ``max_disp`` columns at the border where candidates
    fall outside the other image).

    Args:
        matcher: a built matcher, or a registered name built with ``max_disp`` and ``kwargs``.
        max_disp: search range when building by name (default :data:`DEFAULT_MAX_DISP`); a
            built matcher keeps its own, which must be at most 64 (half the width).
        device: where the pair goes (default CPU); ``"cuda"`` checks a GPU run.
        right_view: whether ``disparity_right`` is required (True: filters such as lrc need
            it); with False a None ``disparity_right`` passes.
        min_accuracy, min_density: thresholds of the accuracy test.
        **kwargs: arguments of the matcher, when built by name.

    Returns:
        What was measured: ``accuracy``, ``density``, ``accuracy_right``, ``density_right``.

    Raises:
        AssertionError: the matcher breaks the contract; the message says how.
        ValueError: ``max_disp`` is too large for the pair.
    """
    if isinstance(matcher, str):
        kwargs = {"max_disp": DEFAULT_MAX_DISP if max_disp is None else max_disp, **kwargs}
    elif max_disp is not None and getattr(matcher, "max_disp", max_disp) != max_disp:
        raise ValueError(f"max_disp={max_disp} differs from the built matcher's "
                         f"{matcher.max_disp}; build it with the one you want checked")
    matcher, who = _built("matcher", matcher, kwargs)
    if not isinstance(matcher, Matcher):
        raise _fail(f"{who}: is a {type(matcher).__name__}, not a revlight.Matcher subclass")
    disp_max = matcher.max_disp
    height, width = PAIR_SIZE
    if not isinstance(disp_max, int) or not 1 <= disp_max <= width // 2:
        raise ValueError(f"{who}: the checks match {height} x {width} images and need "
                         f"1 <= max_disp <= {width // 2}, got {disp_max!r}; build it with a "
                         f"smaller max_disp (the scenes' largest disparity is 14.2 px)")
    pair = make_stereo_pair(device=_device(device))
    left, right = pair.left.clone(), pair.right.clone()

    matching = _run(who, "matcher(left, right)", matcher, left, right)
    if not isinstance(matching, Matching):
        raise _fail(f"{who}: matcher(left, right) must return a revlight.Matching, got "
                    f"{type(matching).__name__}")
    if not (torch.equal(left, pair.left) and torch.equal(right, pair.right)):
        raise _fail(f"{who}: matcher(left, right) changed its input images in place")
    views = [("disparity", matching.disparity)]
    if matching.disparity_right is not None or right_view:
        if matching.disparity_right is None:
            raise _fail(f"{who}: Matching.disparity_right is None; filters such as lrc need "
                        "the right view (pass right_view=False if the matcher cannot give it)")
        views.append(("disparity_right", matching.disparity_right))
    for what, disparity in views:
        _check_map(who, f"Matching.{what}", disparity, left)
        low, high = float(disparity.min()), float(disparity.max())
        if low < 0 or high > disp_max:
            raise _fail(f"{who}: Matching.{what} spans [{low:g}, {high:g}], outside "
                        f"[0, max_disp = {disp_max}]")

    _check_cost(who, matcher, matching, left, right)

    single = _run(who, "matcher on one frame", matcher, left[1:].clone(), right[1:].clone())
    if isinstance(single, Matching) and isinstance(single.disparity, Tensor) and (
        single.disparity.shape == matching.disparity[1:].shape
    ):
        same = ((single.disparity - matching.disparity[1:]).abs() <= 1e-3).float().mean()
        if same < 0.99:
            raise _fail(f"{who}: frame 1 of a batch of 2 gets other disparities alone than in "
                        f"the batch ({float(same):.1%} equal): the frames of a batch must be "
                        "matched independently")
    else:
        raise _fail(f"{who}: matching one frame gave {_shape(getattr(single, 'disparity', single))}"
                    f" instead of 1 x 1 x {height} x {width}")

    narrower = right[..., : width - 8].clone()
    try:
        matcher(left, narrower)
    except ValueError:
        pass
    except Exception as exc:
        raise _fail(f"{who}: a left {_shape(left)} and a right {_shape(narrower)} image raised "
                    f"{type(exc).__name__} ({exc}) instead of ValueError; call "
                    "revlight.check_pair(left, right) first") from exc
    else:
        raise _fail(f"{who}: accepted a left {_shape(left)} and a right {_shape(narrower)} "
                    "image; a pair of different sizes must raise ValueError (call "
                    "revlight.check_pair(left, right) first)")

    x = torch.arange(width, device=left.device).view(1, 1, 1, width)
    region = pair.noc & (x >= disp_max) & (pair.disparity <= disp_max)
    report = {}
    acc, density = accuracy(matching.disparity, pair.disparity, region)
    report.update(accuracy=acc, density=density)
    if len(views) == 2:
        region_right = pair.noc_right & (x < width - disp_max) & (pair.disparity_right <= disp_max)
        acc_r, density_r = accuracy(matching.disparity_right, pair.disparity_right, region_right)
        report.update(accuracy_right=acc_r, density_right=density_r)
    for view, suffix in (("left", ""), ("right", "_right")):
        if f"accuracy{suffix}" not in report:
            continue
        acc, density = report[f"accuracy{suffix}"], report[f"density{suffix}"]
        if density < min_density:
            raise _fail(f"{who}: only {density:.1%} of the {view} view's non-occluded pixels get "
                        f"a valid disparity on the kit's pair (at least {min_density:.0%} "
                        "needed)")
        if acc < min_accuracy:
            raise _fail(f"{who}: only {acc:.1%} of the {view} view's valid disparities are "
                        f"within {TOLERANCE:g} px of the truth on the kit's pair (at least "
                        f"{min_accuracy:.0%} needed; working matchers give 70-82%): is the "
                        "volume indexed as left x against right x - d, lower cost = better?")
    return report


def _check_cost(who: str, matcher: Matcher, matching: Matching, left: Tensor,
                right: Tensor) -> None:
    batch, _, height, width = left.shape
    expected = (batch, matcher.max_disp + 1, height, width)
    overrides_call = type(matcher).__call__ is not Matcher.__call__
    try:
        volume = matcher.cost_volume(left, right)
    except NotImplementedError:
        volume = None
    except Exception as exc:
        raise _fail(f"{who}: cost_volume(left, right) raised {type(exc).__name__}: {exc}") from exc
    if volume is not None:
        if not isinstance(volume, Tensor) or tuple(volume.shape) != expected or (
            not volume.is_floating_point()
        ):
            raise _fail(f"{who}: cost_volume(left, right) must return a float B x (max_disp+1)"
                        f" x H x W = {' x '.join(map(str, expected))} tensor, got "
                        f"{_shape(volume)}")
        if volume.device != left.device:
            raise _fail(f"{who}: cost_volume is on {volume.device}, its inputs on {left.device}")
    cost = matching.cost
    if cost is None:
        if not overrides_call:
            raise _fail(f"{who}: Matching.cost is None, but the matcher does not override "
                        "__call__: the shared one returns the volume")
        return
    if volume is None:
        raise _fail(f"{who}: Matching.cost is a volume, but cost_volume(left, right) raises "
                    "NotImplementedError; give the volume there too")
    if not isinstance(cost, Tensor) or tuple(cost.shape) != expected or (
        not cost.is_floating_point()
    ):
        raise _fail(f"{who}: Matching.cost must be None or the B x (max_disp+1) x H x W = "
                    f"{' x '.join(map(str, expected))} volume, got {_shape(cost)}")
    if cost.device != left.device:
        raise _fail(f"{who}: Matching.cost is on {cost.device}, its inputs on {left.device}")
    if not torch.allclose(cost.float(), volume.float(), rtol=1e-4, atol=1e-5, equal_nan=True):
        raise _fail(f"{who}: Matching.cost differs from cost_volume(left, right) of the same "
                    "pair: Matching.cost must be the matcher's volume")


# -- filter -----------------------------------------------------------------------------------
def check_filter(
    filter: Any,  # noqa: A002 - the kind's name
    /,
    *,
    matcher: Matcher | str = "bm",
    min_gain: float = FILTER_MIN_GAIN,
    device: str | torch.device | None = None,
    **kwargs: Any,
) -> dict[str, float]:
    """Check a filter against the filter contract, on the kit's noisy synthetic pair.

    Checked: ``filter(matching, left, right, matcher)`` returns a bool mask B x 1 x H x W on
    the inputs' device, without changing the matching; the valid pixels it keeps (at least
    1 %) are right (within :data:`TOLERANCE`) more often than all valid pixels, by
    ``min_gain``; given a matching with no cost volume and no right view, it returns such a
    mask or raises ValueError saying what it needs.

    Args:
        filter: a built filter, or a registered name built with ``kwargs``.
        matcher: the matcher whose matching is filtered, built or a registered name (built
            with ``max_disp`` = :data:`DEFAULT_MAX_DISP`).
        min_gain: how much more accurate the kept pixels must be; 0 for a filter that is not
            meant to select (``none``: every valid pixel), which then must not make it worse.
        device: where the pair goes (default CPU).
        **kwargs: arguments of the filter, when built by name.

    Returns:
        ``accuracy`` (all valid pixels), ``kept_accuracy``, ``kept`` (share of valid pixels).

    Raises:
        AssertionError: the filter breaks the contract; the message says how.
    """
    filter, who = _built("filter", filter, kwargs)  # noqa: A001
    if not callable(filter):
        raise _fail(f"{who}: is a {type(filter).__name__}, which is not callable")
    if isinstance(matcher, str):
        matcher = revlight.build("matcher", matcher, max_disp=DEFAULT_MAX_DISP)
    pair = make_stereo_pair(photometric=True, device=_device(device))
    left, right = pair.left, pair.right
    matching = matcher(left, right)
    before = [t.clone() if isinstance(t, Tensor) else t
              for t in (matching.disparity, matching.disparity_right, matching.cost)]

    mask = _run(who, "filter(matching, left, right, matcher)", filter, matching, left, right,
                matcher)
    _check_map(who, "the mask", mask, left, dtype=torch.bool)
    for name, old in zip(("disparity", "disparity_right", "cost"), before):
        new = getattr(matching, name)
        if isinstance(old, Tensor) and not (
            isinstance(new, Tensor) and torch.equal(old.nan_to_num(), new.nan_to_num())
        ):
            raise _fail(f"{who}: changed Matching.{name} of the matching it filtered")

    width = left.shape[-1]
    x = torch.arange(width, device=left.device).view(1, 1, 1, width)
    region = pair.noc & (x >= matcher.max_disp)
    base, _ = accuracy(matching.disparity, pair.disparity, region)
    kept_accuracy, _ = accuracy(matching.disparity, pair.disparity, region & mask)
    valid = region & (matching.disparity > 0)
    kept = int((valid & mask).sum()) / max(1, int(valid.sum()))  # share of the valid pixels
    if kept < 0.01:
        raise _fail(f"{who}: keeps {kept:.2%} of the valid pixels of {matcher!r} on the kit's "
                    "pair; a filter must keep some")
    if kept_accuracy < base + min_gain - 1e-9:
        raise _fail(f"{who}: the pixels it keeps are right {kept_accuracy:.1%} of the time, "
                    f"all valid pixels {base:.1%} (at least +{min_gain:.0%} needed): the mask "
                    "must keep the trustworthy pixels (True = keep)")

    for what, reduced in (
        ("a matching without a cost volume (cost=None)",
         Matching(matching.disparity.clone(), _clone(matching.disparity_right), None)),
        ("a matching without a cost volume or a right view",
         Matching(matching.disparity.clone(), None, None)),
    ):
        try:
            other = filter(reduced, left, right, matcher)
        except ValueError:
            continue
        except Exception as exc:
            raise _fail(f"{who}: given {what}, raised {type(exc).__name__} ({exc}); a filter "
                        "that needs what is missing raises ValueError saying so") from exc
        _check_map(who, f"the mask of {what}", other, left, dtype=torch.bool)
    return {"accuracy": base, "kept_accuracy": kept_accuracy, "kept": kept}


def _clone(tensor: Tensor | None) -> Tensor | None:
    return None if tensor is None else tensor.clone()


# -- backbone and completion ------------------------------------------------------------------
def _round_up(value: int, multiple: int) -> int:
    return -(-value // multiple) * multiple


def _check_outputs(who: str, what: str, outputs: Any, like: Tensor) -> list[Tensor]:
    if not isinstance(outputs, (list, tuple)) or not outputs:
        raise _fail(f"{who}: {what} must return a non-empty list of B x 1 x H x W disparities, "
                    f"got {type(outputs).__name__}"
                    + (f" of {len(outputs)}" if isinstance(outputs, (list, tuple)) else ""))
    for i, out in enumerate(outputs):
        _check_map(who, f"{what}[{i}] (of {len(outputs)})", out, like)
    return list(outputs)


def _check_gradients(who: str, net: nn.Module, outputs: list[Tensor]) -> None:
    loss = sum(out.mean() for out in outputs)
    if not loss.requires_grad:
        if any(p.requires_grad for p in net.parameters()):
            raise _fail(f"{who}: the training outputs do not depend on any parameter (no "
                        "gradient): is the forward detached?")
        return
    _run(who, "backward() from the training outputs", loss.backward)
    missing = [n for n, p in net.named_parameters() if p.requires_grad and p.grad is None]
    if missing:
        more = f" and {len(missing) - 5} more" if len(missing) > 5 else ""
        raise _fail(f"{who}: no gradient reaches {', '.join(missing[:5])}{more} from the "
                    "training outputs; parameters no output uses should have "
                    "requires_grad=False")
    bad = [n for n, p in net.named_parameters()
           if p.grad is not None and not torch.isfinite(p.grad).all()]
    if bad:
        raise _fail(f"{who}: NaN or infinite gradients at {', '.join(bad[:5])}")


def check_backbone(
    backbone: nn.Module | str,
    /,
    *,
    size: tuple[int, int] | None = None,
    batch: int = 2,
    device: str | torch.device | None = None,
    **kwargs: Any,
) -> dict[str, Any]:
    """Check a stereo backbone against the backbone contract, on synthetic pairs.

    Checked: it is an ``nn.Module`` with an integer class attribute ``multiple`` and a
    ``loss_weights`` attribute; on a B x 3 x H x W pair (H, W multiples of ``multiple``) in
    training mode it returns a list of ``len(loss_weights)`` finite B x 1 x H x W float32
    maps (full resolution, coarse to fine) on the inputs' device, from which a gradient reaches
    every parameter that requires one; in eval mode, the finest map alone (a list of one); a
    size that is not a multiple gives a full-resolution map or a ValueError. The module's mode
    is restored and its gradients cleared afterwards.

    Args:
        backbone: a built network, or a registered name built with ``kwargs`` (after
            ``torch.manual_seed(0)``; give a small ``max_disp``, such as 16).
        size: H x W of the pair; default the smallest multiples of ``multiple`` of at least
            64 x 64.
        batch: frames of the pair (at most 2; batch norm in training mode wants 2).
        device: where the network and the pair go (default CPU).
        **kwargs: arguments of the backbone, when built by name.

    Returns:
        ``outputs`` (training outputs), ``size`` (H, W).

    Raises:
        AssertionError: the backbone breaks the contract; the message says how.
    """
    net, who = _built_module("backbone", backbone, kwargs)
    multiple = getattr(type(net), "multiple", None)
    if isinstance(multiple, bool) or not isinstance(multiple, int) or multiple < 1:
        raise _fail(f"{who}: needs a class attribute `multiple`, a positive int (H and W must "
                    f"be multiples of it), got {multiple!r}")
    weights = getattr(net, "loss_weights", None)
    if not isinstance(weights, Sequence) or isinstance(weights, str) or not weights:
        raise _fail(f"{who}: needs an attribute `loss_weights`, one weight per training "
                    f"output, got {weights!r}")
    if size is None:
        size = (_round_up(64, multiple), _round_up(64, multiple))
    height, width = size
    if height % multiple or width % multiple:
        raise ValueError(f"{who}: size {height} x {width} is not a multiple of {multiple}")
    device = _device(device)
    pair = make_stereo_pair(PAIR_SEEDS[:batch], height, width, device=device)
    left, right = pair.left, pair.right
    was_training = net.training
    net.to(device)
    try:
        net.train()
        outputs = _check_outputs(who, "forward(left, right) in training mode",
                                 _run(who, "forward(left, right) in training mode", net, left,
                                      right), left)
        if len(outputs) != len(weights):
            raise _fail(f"{who}: returns {len(outputs)} maps in training mode but has "
                        f"{len(weights)} loss_weights; one weight per training output")
        _check_gradients(who, net, outputs)
        del outputs
        net.eval()
        with torch.no_grad():
            finest = _check_outputs(who, "forward(left, right) in eval mode",
                                    _run(who, "forward(left, right) in eval mode", net, left,
                                         right), left)
            if len(finest) != 1:
                raise _fail(f"{who}: returns {len(finest)} maps in eval mode; the contract is "
                            "the finest alone, [finest]")
            if multiple > 1:
                odd = left[..., : width - multiple // 2], right[..., : width - multiple // 2]
                try:
                    out = net(*odd)
                except ValueError:
                    pass
                except Exception as exc:
                    raise _fail(f"{who}: a {height} x {width - multiple // 2} pair (not a "
                                f"multiple of {multiple}) raised {type(exc).__name__} ({exc}) "
                                "instead of ValueError") from exc
                else:
                    _check_outputs(who, f"forward on a {height} x {width - multiple // 2} pair",
                                   out, odd[0])
    finally:
        net.zero_grad(set_to_none=True)
        net.train(was_training)
    return {"outputs": len(weights), "size": (height, width)}


def check_completion(
    completion: nn.Module | str,
    /,
    *,
    size: tuple[int, int] = PAIR_SIZE,
    batch: int = 2,
    device: str | torch.device | None = None,
    **kwargs: Any,
) -> dict[str, Any]:
    """Check a completion network against the completion contract, on synthetic data.

    Checked: it is an ``nn.Module``; ``forward(image, sparse)`` (B x 3 x H x W, and B x 1 x H x W
    holding the true disparity at about 5 % of the pixels, 0 elsewhere) returns a non-empty
    list of finite B x 1 x H x W float32 dense disparities on the inputs' device, in training
    mode (a gradient reaching every parameter that requires one) and in eval mode. The
    module's mode is restored and its gradients cleared afterwards.

    Args:
        completion: a built network, or a registered name built with ``kwargs`` (after
            ``torch.manual_seed(0)``; monoresmatch takes ``width=0.25`` for a small one).
        size: H x W of the input (64 x 128 by default, a multiple of 64).
        batch: frames (at most 2).
        device: where the network and the data go (default CPU).
        **kwargs: arguments of the network, when built by name.

    Returns:
        ``outputs`` (maps in training mode), ``size``.

    Raises:
        AssertionError: the network breaks the contract; the message says how.
    """
    net, who = _built_module("completion", completion, kwargs)
    device = _device(device)
    pair = make_stereo_pair(PAIR_SEEDS[:batch], *size, device=device)
    generator = torch.Generator().manual_seed(0)
    points = (torch.rand(pair.disparity.shape, generator=generator) < 0.05).to(device)
    sparse = torch.where(points, pair.disparity, 0.0)
    image = pair.left
    was_training = net.training
    net.to(device)
    try:
        net.train()
        outputs = _check_outputs(who, "forward(image, sparse) in training mode",
                                 _run(who, "forward(image, sparse)", net, image, sparse), image)
        _check_gradients(who, net, outputs)
        count = len(outputs)
        del outputs
        net.eval()
        with torch.no_grad():
            _check_outputs(who, "forward(image, sparse) in eval mode",
                           _run(who, "forward(image, sparse) in eval mode", net, image, sparse),
                           image)
    finally:
        net.zero_grad(set_to_none=True)
        net.train(was_training)
    return {"outputs": count, "size": tuple(size)}


# -- dataset ----------------------------------------------------------------------------------
def check_dataset(dataset: Any, /, *, samples: int = 2, **kwargs: Any) -> dict[str, Any]:
    """Check a dataset against the batch contract (:mod:`revlight.data.batch`).

    Checked: it is a ``torch.utils.data.Dataset`` with ``len`` > 0; its first and last samples
    (up to ``samples`` of them) are dicts in the batch contract (``left``, ``right`` 3 x H x W
    float32 in [0, 1] of the same size, disparities 1 x H x W float32, finite, >= 0 with
    0 = invalid, ``gt_noc`` only where ``gt`` is valid, bool masks, ``meta`` with its keys and
    a non-empty string ``id``, unique); and two samples of the same size collate into a batch
    in the contract.

    Args:
        dataset: a built dataset, or a registered name built with ``kwargs`` (e.g.
            ``check_dataset("synth", root=make_synth_dataset(tmp_path), n_train=2,
            n_test=1, height=64, width=128, split="training")``).
        samples: how many samples to read.
        **kwargs: arguments of the dataset, when built by name.

    Returns:
        ``len``, ``keys`` (of the first sample, sorted), ``size`` (H, W of the first sample).

    Raises:
        AssertionError: the dataset breaks the contract; the message says how.
    """
    from torch.utils.data import Dataset, default_collate

    ds, who = _built("dataset", dataset, kwargs)
    if not isinstance(ds, Dataset):
        raise _fail(f"{who}: is a {type(ds).__name__}, not a torch.utils.data.Dataset")
    length = _run(who, "len(dataset)", len, ds)
    if not isinstance(length, int) or length <= 0:
        raise _fail(f"{who}: len(dataset) is {length!r}; a dataset to check needs samples")
    indices = sorted({*range(max(1, min(samples - 1, length))), length - 1})
    read = []
    for index in indices:
        sample = _run(who, f"dataset[{index}]", ds.__getitem__, index)
        _check_sample(who, index, sample)
        read.append(sample)
    ids = [s["meta"]["id"] for s in read]
    if len(set(ids)) != len(ids):
        raise _fail(f"{who}: samples {indices} share ids {ids}; every sample has its own id")
    first = read[0]
    keys = sorted(first)
    for index, sample in zip(indices[1:], read[1:]):
        if sorted(sample) != keys:
            raise _fail(f"{who}: sample {index} has keys {sorted(sample)}, sample 0 {keys}; "
                        "every sample of a dataset has the same keys")
    same_size = [s for s in read if s["left"].shape == first["left"].shape]
    if len(same_size) >= 2:
        batch = _run(who, "collating two samples", default_collate, same_size[:2])
        try:
            check_batch(batch)
        except ValueError as exc:
            raise _fail(f"{who}: a batch of two samples breaks the batch contract: "
                        f"{exc}") from exc
    return {"len": length, "keys": keys, "size": tuple(first["left"].shape[1:])}


def _check_sample(who: str, index: int, sample: Any) -> None:
    where = f"{who}: dataset[{index}]"
    if not isinstance(sample, dict):
        raise _fail(f"{where} is a {type(sample).__name__}, not a dict in the batch contract")
    try:
        check_sample(sample)
    except (ValueError, AttributeError, TypeError) as exc:
        raise _fail(f"{where} breaks the batch contract: {exc}") from exc
    meta = sample["meta"]
    if not isinstance(meta.get("id"), str) or not meta["id"]:
        raise _fail(f"{where}: meta['id'] must be a non-empty string, got {meta.get('id')!r}")
    for key in IMAGE_KEYS:
        image = sample[key]
        if not torch.isfinite(image).all() or image.min() < 0 or image.max() > 1:
            raise _fail(f"{where}: '{key}' must hold finite values in [0, 1], got "
                        f"[{float(image.min()):g}, {float(image.max()):g}]")
    for key in DISPARITY_KEYS:
        if key not in sample:
            continue
        disparity = sample[key]
        if not torch.isfinite(disparity).all():
            raise _fail(f"{where}: '{key}' has NaN or infinite values; invalid pixels are 0")
        if disparity.min() < 0:
            raise _fail(f"{where}: '{key}' has negative values (down to "
                        f"{float(disparity.min()):g}); invalid pixels are 0")
    if "gt" in sample and "gt_noc" in sample:
        outside = (sample["gt_noc"] > 0) & (sample["gt"] <= 0)
        if outside.any():
            raise _fail(f"{where}: 'gt_noc' is valid at {int(outside.sum())} pixels where 'gt' "
                        "is not; the non-occluded ground truth is a part of all of it")


# -- pytest fixtures --------------------------------------------------------------------------
try:
    import pytest
except ImportError:  # pragma: no cover - components can be built without pytest
    pytest = None  # type: ignore[assignment]

if pytest is not None:
    __all__ += FIXTURES

    @pytest.fixture
    def stereo_pair() -> StereoPair:
        """The kit's clean synthetic pair (:func:`make_stereo_pair`): 2 x 3 x 64 x 128 images,
        their exact disparities and non-occluded masks; new tensors for every test."""
        return make_stereo_pair()

    @pytest.fixture(scope="session")
    def synth_root(tmp_path_factory: Any) -> Path:
        """A tiny synthetic dataset (:func:`make_synth_dataset`: 2 training frames, 1 testing
        frame, 64 x 128), written once per test session; read it, do not change it."""
        return make_synth_dataset(tmp_path_factory.mktemp("revlight_synth"))

    @pytest.fixture
    def isolated_registries() -> Iterator[dict[str, Registry]]:
        """Register components and load plugins in a test; undone afterwards
        (:func:`restored_registries`)."""
        with restored_registries() as registries:
            yield registries
