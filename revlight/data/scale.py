"""Is a disparity map stored at the scale it is read with? The images say.

A 16-bit PNG disparity holds round(disparity x 256); one written with another factor K reads
as the true disparity x K / 256, with nothing in the file to tell. Its values alone betray
only the extremes (all under 1 px, saturated at 65535: :func:`revlight.data.datasets.base.
scale_problem`): a map stored x128 or x512 reads as half or twice the truth, well inside what
a frame allows. The frame's images do tell: the right image sampled at ``x - d`` reproduces
the left one best at the true disparity. :func:`stored_scale` measures that photometric error
(mean absolute grey difference, bilinear sampling) on a sample of the map's pixels for the
values as read and for each power-of-two multiple of them, and names a multiple that fits
the images clearly better (its error under :data:`BETTER` of the error as read).

Measured on the synthetic frames (20 seeds each of ``mixed`` and ``rich`` textures, at
64 x 128 and 128 x 384): at the true scale the best other multiple's error is at least 1.01
times the true one (1.09 on 20 dataset frames of ``task=synth``), so a map read at its true
scale is never flagged at 0.8. A map stored x16, x128 or x512 gives the right multiple a
median error ratio of 0.52-0.65 at 128 x 384 with mixed textures (flagged on nearly every
frame) and 0.71-0.84 on the others (flagged on a third to a half of the frames): a task that
reads many frames stops at the first flagged one. A map whose values the images cannot decide
(too few pixels, all outside the image at every multiple) is not flagged.
"""

from __future__ import annotations

import numpy as np

#: Multiples of the values as read that are tried: a file stored x K needs 256 / K.
MULTIPLES = (1 / 16, 1 / 8, 1 / 4, 1 / 2, 2.0, 4.0, 8.0, 16.0)
#: A multiple is named when its error is under this share of the error as read.
BETTER = 0.8
#: Fewest pixels (in the image at a multiple) that give a verdict.
FEWEST = 200


def _grey(image: np.ndarray) -> np.ndarray:
    return image.mean(axis=2) if image.ndim == 3 else image


def _error(left: np.ndarray, right: np.ndarray, ys: np.ndarray, xs: np.ndarray,
           d: np.ndarray) -> float | None:
    """Mean |left(y, x) - right(y, x - d)| over the pixels whose match lies in the image."""
    w = right.shape[1]
    xr = xs - d
    inside = (xr >= 0) & (xr <= w - 1)
    if int(inside.sum()) < FEWEST:
        return None
    ys, xs, xr = ys[inside], xs[inside], xr[inside]
    x0 = np.floor(xr).astype(np.int64)
    x1 = np.minimum(x0 + 1, w - 1)
    a = (xr - x0).astype(np.float32)
    sampled = right[ys, x0] * (1 - a) + right[ys, x1] * a
    return float(np.abs(left[ys, xs] - sampled).mean())


def stored_scale(left: np.ndarray, right: np.ndarray, disparity: np.ndarray,
                 pixels: int = 20000) -> tuple[float, float, float] | None:
    """The multiple of ``disparity`` that the images fit clearly better, or None.

    Args:
        left, right: H x W x 3 (or H x W) images in [0, 1].
        disparity: H x W left-view disparity as read (0 = invalid).
        pixels: at most this many valid pixels are measured (evenly spread).

    Returns:
        ``(multiple, error as read, error at the multiple)`` where the multiple's error is
        under :data:`BETTER` of the error as read; None where the values as read fit best,
        or where too few pixels give a verdict.
    """
    ys, xs = np.nonzero(disparity > 0)
    if ys.size < FEWEST:
        return None
    step = max(1, ys.size // pixels)
    ys, xs = ys[::step], xs[::step]
    values = disparity[ys, xs].astype(np.float32)
    grey_l, grey_r = _grey(left).astype(np.float32), _grey(right).astype(np.float32)
    as_read = _error(grey_l, grey_r, ys, xs, values)
    if as_read is None or as_read == 0:
        return None
    best = None
    for multiple in MULTIPLES:
        error = _error(grey_l, grey_r, ys, xs, values * multiple)
        if error is not None and error < BETTER * as_read and (best is None or error < best[2]):
            best = (multiple, as_read, error)
    return best


def scale_message(found: tuple[float, float, float], output: bool = False) -> str:
    """The line of a map :func:`stored_scale` found at another scale; ``output``: a method's
    output (proxies, predictions), which may also be that far off by itself (a network early
    in its training is: a 1-step PSMNet's predictions fit x1/16 better)."""
    multiple, as_read, error = found
    cause = (f"stored x{256 / multiple:g} instead of x256, or the method that made it is that "
             "far off" if output else f"stored x{256 / multiple:g} instead of x256? expected "
             "round(disparity * 256)")
    return (f"the images match this map far better with its values x{multiple:g} (photometric "
            f"error {error:.3f} against {as_read:.3f} as read): {cause}")
