"""Consensus distillation: many MCN inferences per frame, their mean where they agree.

For one frame the completion network runs ``n`` times, each inference with

- R (``random_sampling``): its own random subset D''_i of the sparse proxies D' (each point
  kept with probability ``p``); without R every inference gets all of D';
- A (``augment``): a colour change of the image and a horizontal flip of image and input
  points, the output flipped back: exactly every other inference (``balanced_flip``, the
  authors' code: N/2 draws on the frame and N/2 on its mirror) or each with probability
  ``flip_p``; the frame is mirrored as it is, before any padding (so the padding stays on
  the bottom and right of every input, as the network was trained); the colour change,
  made with probability ``colour_p``, is drawn once per frame and shared by its ``n``
  inferences (``colour="frame"`` with ``colour_p=1``: the authors' code, whose test loader
  changes every frame's colours once) or drawn for each inference (``colour="inference"``
  with ``colour_p=0.5``: the paper's description);

The network sees the frame padded to its ``multiple`` (revlight's default), or resized to
``size`` (the authors' code on KITTI: 384 x 1280, image and points nearest, points scaled by
the width ratio; each prediction resized back bilinearly and scaled by the inverse ratio);
and the per-pixel mean and population variance of the ``n`` predictions are accumulated on
the fly (a batch of inferences at a time, nothing per hypothesis kept). C: the proxy is the
mean where the variance is below ``gamma`` (px^2) and invalid elsewhere; ``gamma = None``
keeps the mean everywhere. One inference with neither R nor A is the plain MCN.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch import Tensor

# The completion network's inputs, as its training draws them: every inference draws alike.
from revlight.completion.inputs import (pad_to_multiple, resize_input, resize_output,
                                       sample_points)
from revlight.registry import Contract

#: The contract of the ``consensus`` kind, checked on every consensus the registry builds.
CONTRACT = Contract(
    "consensus(model, image 1 x 3 x H x W, proxy 1 x 1 x H x W) -> (proxy, variance), each"
    " 1 x 1 x H x W: the distilled proxy (0 = invalid) and the per-pixel variance of the"
    " model's inferences; model(image, sparse) -> list of disparities, finest last.",
    callable,
    "a callable",
)

__all__ = ["Consensus", "StreamingMoments", "colour_jitter", "pad_to_multiple", "sample_points"]


class StreamingMoments:
    """Per-pixel mean and population variance of a stream of maps, a batch at a time.

    Batches are merged with Chan et al.'s pairwise update (numerically stable, and exact
    whatever the batch sizes), so ``n`` maps never need to be held at once.
    """

    def __init__(self) -> None:
        self.count = 0
        self.mean: Tensor | None = None
        self._m2: Tensor | None = None

    def update(self, maps: Tensor) -> None:
        """Add ``maps`` (K x ...): K more samples of the per-pixel distribution."""
        k = maps.shape[0]
        if k == 0:
            return
        maps = maps.double()
        batch_mean = maps.mean(0)
        batch_m2 = ((maps - batch_mean) ** 2).sum(0)
        if self.count == 0:
            self.mean, self._m2, self.count = batch_mean, batch_m2, k
            return
        total = self.count + k
        delta = batch_mean - self.mean
        self.mean = self.mean + delta * (k / total)
        self._m2 = self._m2 + batch_m2 + delta * delta * (self.count * k / total)
        self.count = total

    @property
    def variance(self) -> Tensor:
        """Population variance (divided by the number of samples)."""
        if self.count == 0:
            raise ValueError("no samples yet")
        return self._m2 / self.count


def colour_jitter(images: Tensor, p: float, gamma: tuple[float, float] = (0.8, 1.2),
                  brightness: tuple[float, float] = (0.5, 2.0),
                  gains: tuple[float, float] = (0.8, 1.2),
                  generator: torch.Generator | None = None) -> Tensor:
    """Independent colour changes of each image of a batch (B x 3 x H x W in [0, 1]).

    Each image is changed with probability ``p``: a gamma, a brightness factor and
    per-channel gains drawn uniformly from the ranges (the training augmentation's).
    """
    b, dev = images.shape[0], images.device

    def uniform(lo: float, hi: float, *shape: int) -> Tensor:
        return torch.rand((b, *shape), generator=generator, device=dev) * (hi - lo) + lo

    on = (torch.rand(b, generator=generator, device=dev) < p).view(b, 1, 1, 1)
    g = uniform(*gamma, 1, 1, 1)
    k = uniform(*brightness, 1, 1, 1) * uniform(*gains, 3, 1, 1)
    changed = (images.clamp(0, 1) ** g * k).clamp(0, 1)
    return torch.where(on, changed, images)


#: How A's colour changes are drawn: once per frame (the code) or per inference (the paper).
COLOUR_DRAWS = ("frame", "inference")


def _final(model: Callable[[Tensor, Tensor], list[Tensor]], image: Tensor,
           sparse: Tensor) -> Tensor:
    """The model's last (finest) map: from its ``final_disparity(image, sparse)`` where it
    has one (MonoResMatch's, which skips resizing the maps only training reads), else
    ``model(image, sparse)[-1]``."""
    final = getattr(model, "final_disparity", None)
    return final(image, sparse) if callable(final) else model(image, sparse)[-1]


@dataclass
class Consensus:
    """The consensus of ``n`` MCN inferences per frame (see the module docstring).

    Args:
        n: inferences per frame (50 in the paper).
        gamma: variance threshold in px^2 (3); None keeps the mean everywhere (no C).
        p: input-point probability with R (1/20 for BM/W, 1/200 for SGM/L proxies).
        random_sampling: R, a fresh random subset per inference (False: all points).
        augment: A, colour changes and random flips per inference.
        flip_p: probability of a flip of one inference under A, without ``balanced_flip``.
        balanced_flip: under A, mirror exactly every other inference (the authors' code: 25
            draws on the image and 25 on its mirror); False: draw each flip.
        colour_p: probability of a colour change under A (of the frame, or of each
            inference).
        colour: ``"frame"``: one colour change per frame, applied to all its inferences (the
            code); ``"inference"``: one per inference.
        batch: inferences run together (memory grows with it).
        multiple: inputs are padded to a multiple of this (the network's need).
        size: ``(height, width)`` the frame is resized to instead (multiples of
            ``multiple``; the authors' KITTI size is 384 x 1280); None: padded.
    """

    n: int = 50
    gamma: float | None = 3.0
    p: float = 0.05
    random_sampling: bool = True
    augment: bool = True
    flip_p: float = 0.5
    balanced_flip: bool = True
    colour_p: float = 1.0
    colour: str = "frame"
    batch: int = 10
    multiple: int = 64
    size: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        if self.colour not in COLOUR_DRAWS:
            raise ValueError(f"colour must be one of {', '.join(COLOUR_DRAWS)}, got "
                             f"{self.colour!r}")
        if self.n < 1 or self.batch < 1:
            raise ValueError(f"n and batch must be at least 1, got n={self.n}, batch={self.batch}")
        if self.gamma is not None and not self.gamma > 0:
            raise ValueError(f"gamma must be positive or None, got {self.gamma}")
        if self.gamma is not None and math.isinf(self.gamma):
            self.gamma = None
        if not 0.0 <= self.p <= 1.0:
            raise ValueError(f"p must be in [0, 1], got {self.p}")
        if self.size is not None:
            self.size = (int(self.size[0]), int(self.size[1]))
            if any(v <= 0 or v % self.multiple for v in self.size):
                raise ValueError(f"size must be positive multiples of {self.multiple}, got "
                                 f"{list(self.size)}")

    @torch.no_grad()
    def moments(self, model: Callable[[Tensor, Tensor], list[Tensor]], image: Tensor,
                proxy: Tensor, generator: torch.Generator | None = None) -> tuple[Tensor, Tensor]:
        """Mean and population variance of the ``n`` inferences on one frame.

        Args:
            model: the completion network, ``model(image, sparse) -> list`` (finest last;
                its ``final_disparity(image, sparse)`` gives the last alone where it has one).
            image: 1 x 3 x H x W in [0, 1].
            proxy: 1 x 1 x H x W sparse proxies D', 0 = none.

        Returns:
            ``(mean, variance)``, each 1 x 1 x H x W float32.
        """
        if image.shape[0] != 1 or proxy.shape[0] != 1:
            raise ValueError(f"one frame at a time, got batches of {image.shape[0]} and {proxy.shape[0]}")
        if self.augment and self.colour == "frame":  # one change for all the inferences
            image = colour_jitter(image, self.colour_p, generator=generator)
        h, w = image.shape[-2:]
        if self.size is not None:
            image, proxy = resize_input(image, proxy, self.size)
        stats = StreamingMoments()
        done = 0
        while done < self.n:
            k = min(self.batch, self.n - done)
            images = image.expand(k, -1, -1, -1)
            points = proxy.expand(k, -1, -1, -1)
            if self.random_sampling:
                points = sample_points(points, self.p, generator)
            flips = torch.zeros(k, dtype=torch.bool, device=image.device)
            if self.augment:
                if self.colour == "inference":
                    images = colour_jitter(images, self.colour_p, generator=generator)
                if self.balanced_flip:
                    flips = (torch.arange(done, done + k, device=image.device) % 2) == 1
                else:
                    flips = torch.rand(k, generator=generator, device=image.device) < self.flip_p
                fl = flips.view(k, 1, 1, 1)
                images = torch.where(fl, images.flip(-1), images)
                points = torch.where(fl, points.flip(-1), points)
            images, points, size = pad_to_multiple(images, points, self.multiple)
            out = _final(model, images.contiguous(), points.contiguous())
            out = out[:, :, :size[0], :size[1]]
            out = torch.where(flips.view(k, 1, 1, 1), out.flip(-1), out)
            if self.size is not None:
                out = resize_output(out.float(), (h, w))
            stats.update(out.float())
            done += k
        return stats.mean[None].float(), stats.variance[None].float()

    def select(self, mean: Tensor, variance: Tensor) -> Tensor:
        """The proxy: ``mean`` where ``variance < gamma`` (everywhere without C), 0 elsewhere."""
        keep = torch.isfinite(mean) & (mean > 0)
        if self.gamma is not None:
            keep &= variance < self.gamma
        return torch.where(keep, mean, torch.zeros_like(mean))

    def __call__(self, model: Callable[[Tensor, Tensor], list[Tensor]], image: Tensor,
                 proxy: Tensor, generator: torch.Generator | None = None) -> tuple[Tensor, Tensor]:
        """``(proxy, variance)`` of one frame: the selected mean and the variance map."""
        mean, variance = self.moments(model, image, proxy, generator)
        return self.select(mean, variance), variance
