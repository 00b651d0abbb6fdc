"""The matcher contract shared by every matcher, built-in or plugin.

A matcher turns a rectified pair into a cost volume ``B x (max_disp+1) x H x W`` (lower cost
= better match; candidate ``d`` compares left pixel ``x`` with right pixel ``x - d``;
impossible candidates are ``+inf``). The shared :func:`winner_take_all` turns that volume into
disparities for both views, so a new matcher implements ``cost_volume`` alone.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from torch import Tensor

from revlight.registry import Contract, ContractError, instance_of

#: The contract of the ``matcher`` kind, checked on every matcher the registry builds.
CONTRACT = Contract(
    "A revlight.Matcher built with max_disp. cost_volume(left, right) -> B x (max_disp+1)"
    " x H x W (lower = better, candidate d compares left x with right x - d, impossible ="
    " +inf); matcher(left, right) -> revlight.Matching(disparity, disparity_right, cost)."
    " Images B x 3 x H x W float32 in [0, 1]; disparities B x 1 x H x W, 0 = invalid.",
    instance_of("revlight.matching.base:Matcher"),
    "a revlight.Matcher",
)

#: Elements of one chunk of temporaries in :func:`winner_take_all` (64 MiB of float32).
CHUNK_ELEMENTS = 1 << 24


@dataclasses.dataclass
class Matching:
    """What a matcher returns.

    Attributes:
        disparity: B x 1 x H x W float32, left view, pixels; 0 = invalid.
        disparity_right: B x 1 x H x W float32, right view (right x matches left x + d), or
            None when the matcher cannot give it.
        cost: the cost volume B x (max_disp+1) x H x W, or None when the matcher has none
            (OpenCV's); filters that need costs say so.
    """

    disparity: Tensor
    disparity_right: Tensor | None = None
    cost: Tensor | None = None


#: Scale of the integer image types an array may have: value / scale is in [0, 1].
_INTEGER_SCALES = {np.dtype(np.uint8): 255.0, np.dtype(np.uint16): 65535.0}


def as_image(image: Any, view: str = "left") -> Tensor:
    """An image as the matchers take it, B x C x H x W float32 in [0, 1].

    A tensor is returned as it is (:func:`check_pair` checks it). A numpy array is an RGB
    image H x W x 3, a grey one H x W or H x W x 1, or a batch B x H x W x C: uint8 (divided
    by 255), uint16 (by 65535) or float in [0, 1]. A path (``str`` or ``os.PathLike``) is read
    with :func:`revlight.data.io.read_image` (8- or 16-bit PNG, JPEG, ...; colour as RGB).

    Raises:
        TypeError: neither a tensor, an array nor a path; an array of another type.
        ValueError: an array of another shape, or float values outside [0, 1].
        revlight.data.io.DataError: a path that is missing or not an image.
    """
    if isinstance(image, Tensor):
        return image
    if isinstance(image, (str, os.PathLike)):
        from revlight.data.io import read_image

        image = read_image(image)
    if not isinstance(image, np.ndarray):
        raise TypeError(f"the {view} image must be a torch.Tensor, a numpy array or a path, got "
                        f"{type(image).__name__}")
    array = image[:, :, None] if image.ndim == 2 else image
    if array.ndim == 3:
        array = array[None]
    if array.ndim != 4 or array.shape[3] not in (1, 3):
        raise ValueError(f"the {view} image array must be H x W x 3 (RGB), H x W (grey) or "
                         f"B x H x W x C, got shape {image.shape}")
    if array.dtype in _INTEGER_SCALES:
        scaled = array.astype(np.float32) / _INTEGER_SCALES[array.dtype]
    elif np.issubdtype(array.dtype, np.floating):
        scaled = array.astype(np.float32, copy=False)
        low, high = (float(scaled.min()), float(scaled.max())) if scaled.size else (0.0, 0.0)
        if low < 0.0 or high > 1.0:
            raise ValueError(f"the {view} image array is float with values in [{low:g}, "
                             f"{high:g}]; float images must be in [0, 1] (pass uint8 as "
                             "read, or divide by 255)")
    else:
        raise TypeError(f"the {view} image array must be uint8, uint16 or float in [0, 1], "
                        f"got {array.dtype}")
    return torch.from_numpy(np.ascontiguousarray(scaled.transpose(0, 3, 1, 2)))


def accepts_arrays(method: Callable) -> Callable:
    """Decorate a matcher's ``__call__`` / ``cost_volume(left, right)`` or a filter's
    ``__call__(matching, left, right, matcher)``: numpy arrays and paths given as ``left`` and
    ``right`` become tensors (:func:`as_image`) before ``method`` runs. Every subclass of
    :class:`Matcher` has its two methods decorated already."""
    if getattr(method, "accepts_arrays", False):
        return method
    position = 1 if method.__name__ == "__call__" and _takes_matching(method) else 0

    @functools.wraps(method)
    def wrapper(self: Any, *args: Any, **kwargs: Any) -> Any:
        args = list(args)
        for offset, view in enumerate(("left", "right")):
            index = position + offset
            if index < len(args):
                if args[index] is not None and not isinstance(args[index], Tensor):
                    args[index] = as_image(args[index], view)
            elif kwargs.get(view) is not None and not isinstance(kwargs[view], Tensor):
                kwargs[view] = as_image(kwargs[view], view)
        return method(self, *args, **kwargs)

    wrapper.accepts_arrays = True  # type: ignore[attr-defined]
    return wrapper


def _takes_matching(method: Callable) -> bool:
    """Whether ``method``'s first argument after ``self`` is a filter's ``matching``."""
    import inspect

    names = list(inspect.signature(method).parameters)
    return len(names) > 1 and names[1] == "matching"


def check_pair(left: Tensor, right: Tensor) -> None:
    """Check a stereo pair: float tensors B x C x H x W (C = 1 or 3) of the same shape."""
    for view, image in (("left", left), ("right", right)):
        if not isinstance(image, Tensor):
            raise TypeError(f"the {view} image must be a torch.Tensor, got {type(image).__name__}")
        if image.dim() != 4 or image.shape[1] not in (1, 3):
            raise ValueError(
                f"the {view} image must be B x 3 x H x W (or B x 1 x H x W), got "
                f"{tuple(image.shape)}"
            )
        if not image.is_floating_point():
            raise TypeError(f"the {view} image must be float in [0, 1], got {image.dtype}")
    if left.shape != right.shape:
        raise ValueError(
            f"left and right images differ in shape: {tuple(left.shape)} vs {tuple(right.shape)}"
        )


def build_cost_volume(
    left: Tensor,
    right: Tensor,
    max_disp: int,
    cost_fn: Callable[[Tensor, Tensor], Tensor],
    chunk_elements: int = CHUNK_ELEMENTS,
) -> Tensor:
    """A cost volume from a per-pixel comparison of features, in bounded chunks.

    The right features are shifted by every candidate disparity as strided views of one
    padded copy, a chunk of candidates at a time, so no more than about ``chunk_elements``
    shifted values exist at once.

    Args:
        left: B x C x H x W features of the left view (the image itself, or a transform).
        right: B x C x H x W features of the right view.
        max_disp: the largest candidate disparity D.
        cost_fn: ``cost_fn(left B x C x 1 x H x W, shifted B x C x k x H x W)`` ->
            B x k x H x W costs of k consecutive candidates (lower = better), where
            ``shifted[:, :, i, y, x] = right[:, :, y, x - d_i]``.
        chunk_elements: bound on the elements of one chunk of shifted features.

    Returns:
        B x (D+1) x H x W float32, +inf where ``x - d < 0``.
    """
    batch, channels, height, width = right.shape
    ncand = max_disp + 1
    cost = torch.empty(batch, ncand, height, width, dtype=torch.float32, device=right.device)
    # Window k of the padded rows starts at column k and holds right[x - (max_disp - k)].
    windows = torch.nn.functional.pad(right, (max_disp, 0)).unfold(3, width, 1)
    step = max(1, chunk_elements // max(1, batch * channels * height * width))
    for d0 in range(0, ncand, step):
        d1 = min(ncand, d0 + step)
        shifted = windows[:, :, :, max_disp - d1 + 1:max_disp - d0 + 1].flip(3)
        cost[:, d0:d1] = cost_fn(left.unsqueeze(2), shifted.permute(0, 1, 3, 2, 4))
    x = torch.arange(width, device=right.device)
    d = torch.arange(ncand, device=right.device)
    return cost.masked_fill_((x[None, :] < d[:, None]).view(1, ncand, 1, width), torch.inf)


def winner_take_all(cost: Tensor, chunk_elements: int = CHUNK_ELEMENTS) -> Matching:
    """Disparities of both views from a cost volume, by winner-take-all.

    The left disparity at x is the candidate of lowest cost. The right view reads the same
    volume: right pixel x matches left pixel x + d, so its costs are ``cost[d, y, x + d]``.
    Ties go to the smaller disparity; NaN counts as +inf; a pixel with no finite candidate
    gets 0 (invalid). Rows are processed in chunks so the temporaries stay bounded.

    Args:
        cost: B x (D+1) x H x W, lower = better.
        chunk_elements: bound on the elements of one chunk's temporaries.

    Returns:
        Matching with ``disparity`` and ``disparity_right`` (B x 1 x H x W float32) and
        ``cost`` (the input volume).
    """
    if cost.dim() != 4:
        raise ValueError(f"a cost volume is B x (D+1) x H x W, got {tuple(cost.shape)}")
    batch, ncand, height, width = cost.shape
    left = torch.empty(batch, 1, height, width, dtype=torch.float32, device=cost.device)
    right = torch.empty_like(left)
    x = torch.arange(width, device=cost.device)
    d = torch.arange(ncand, device=cost.device)
    index = x[None, :] + d[:, None]  # D+1 x W: the left column each right pixel reads
    outside = (index >= width).view(1, ncand, 1, width)
    index = index.clamp_(max=width - 1).view(1, ncand, 1, width)
    rows = max(1, chunk_elements // max(1, batch * ncand * width))
    for y0 in range(0, height, rows):
        chunk = cost[:, :, y0:y0 + rows]
        chunk = torch.where(torch.isnan(chunk), torch.inf, chunk)
        left[:, :, y0:y0 + rows] = _argmin_or_zero(chunk)
        from_right = chunk.gather(3, index.expand(batch, ncand, chunk.shape[2], width))
        right[:, :, y0:y0 + rows] = _argmin_or_zero(from_right.masked_fill_(outside, torch.inf))
    return Matching(disparity=left, disparity_right=right, cost=cost)


def fast_winner_take_all(cost: Tensor) -> Matching:
    """:func:`winner_take_all`, bit for bit, without its gather over the whole volume.

    The right view's costs ``cost[:, d, y, x + d]`` are one strided view of the volume.
    Where ``x + d >= W`` that view runs into row y + 1 at column ``x + d - W``; those
    entries are masked to +inf in the last ``D`` columns, the only ones where they occur
    (a small copy), and the last row, whose overrun would leave the plane, goes through the
    shared function, as do volumes whose rows are not laid out one after another.

    Args:
        cost: B x (D+1) x H x W, no NaN.

    Returns:
        Matching(disparity, disparity_right, cost).
    """
    batch, ncand, height, width = cost.shape
    s_b, s_d, s_y, s_x = cost.stride()
    if height < 2 or s_y != width * s_x or s_x < 1:
        return winner_take_all(cost)
    left = _argmin_or_zero(cost)
    right = torch.empty_like(left)
    # Candidates d >= W are impossible for the right view everywhere; without them
    # x + d < 2W, so the overrun is at most one row.
    nd = min(ncand, width)
    above = cost.as_strided(
        (batch, nd, height - 1, width), (s_b, s_d + s_x, s_y, s_x), cost.storage_offset(),
    )
    first = width - nd + 1  # the first column some candidate d < nd overruns from
    right[:, :, :-1, :first] = _argmin_or_zero(above[..., :first])
    if first < width:
        x = torch.arange(first, width, device=cost.device)
        d = torch.arange(nd, device=cost.device)
        overrun = (x[None, :] + d[:, None] >= width).view(1, nd, 1, width - first)
        strip = torch.where(overrun, torch.inf, above[..., first:])
        right[:, :, :-1, first:] = _argmin_or_zero(strip)
    right[:, :, -1:] = winner_take_all(cost[:, :, -1:]).disparity_right
    return Matching(disparity=left, disparity_right=right, cost=cost)


def _argmin_or_zero(cost: Tensor) -> Tensor:
    best, arg = cost.min(dim=1, keepdim=True)
    return torch.where(torch.isfinite(best), arg.to(torch.float32), 0.0)


class Matcher:
    """Base class of matchers.

    Subclasses implement :meth:`cost_volume`; calling the matcher runs it and the shared
    winner-take-all. A matcher with no cost volume (a wrapped library) overrides
    ``__call__`` instead and returns ``Matching(..., cost=None)``. Both methods of every
    subclass take numpy arrays and paths as well as tensors (:func:`accepts_arrays`); the
    result holds tensors.

    Args:
        max_disp: the largest candidate disparity; the volume has ``max_disp + 1`` candidates.
    """

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        for name in ("__call__", "cost_volume"):
            if name in cls.__dict__:
                setattr(cls, name, accepts_arrays(cls.__dict__[name]))

    def __init__(self, max_disp: int = 192) -> None:
        if isinstance(max_disp, bool) or not isinstance(max_disp, int) or max_disp < 1:
            raise ValueError(f"max_disp must be a positive integer, got {max_disp!r}")
        self.max_disp = max_disp

    def __repr__(self) -> str:
        return f"{type(self).__name__}(max_disp={self.max_disp})"

    @accepts_arrays
    def cost_volume(self, left: Tensor, right: Tensor) -> Tensor:
        """Matching costs B x (max_disp+1) x H x W of a pair B x C x H x W (lower = better)."""
        raise NotImplementedError(
            f"{type(self).__name__} implements neither cost_volume(left, right) nor __call__"
        )

    @accepts_arrays
    def __call__(self, left: Tensor, right: Tensor) -> Matching:
        """Match a pair: B x 3 x H x W float32 in [0, 1] each (or what :func:`as_image`
        takes: numpy arrays, paths) -> :class:`Matching`."""
        check_pair(left, right)
        cost = self.cost_volume(left, right)
        batch, _, height, width = left.shape
        expected = (batch, self.max_disp + 1, height, width)
        if not isinstance(cost, Tensor) or tuple(cost.shape) != expected:
            got = tuple(cost.shape) if isinstance(cost, Tensor) else type(cost).__name__
            raise ContractError(
                f"{type(self).__name__}.cost_volume must return B x (max_disp+1) x H x W = "
                f"{expected}, got {got}"
            )
        return winner_take_all(cost)
