"""Pictures of disparity maps: the KITTI colour map and the KITTI error image."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

# The KITTI devkit's disparity colour map: (r, g, b) at eight control points, each point's
# share of the [0, 1] range given by its weight (the last column).
_KITTI_MAP = np.array([
    [0, 0, 0, 114], [0, 0, 1, 185], [1, 0, 0, 114], [1, 0, 1, 174],
    [0, 1, 0, 114], [0, 1, 1, 185], [1, 1, 0, 114], [1, 1, 1, 0],
], dtype=np.float64)

# The devkit's error colours: normalised error ranges and their RGB colour.
_ERROR_MAP = [
    (0.0, 0.0625, (49, 54, 149)), (0.0625, 0.125, (69, 117, 180)),
    (0.125, 0.25, (116, 173, 209)), (0.25, 0.5, (171, 217, 233)),
    (0.5, 1.0, (224, 243, 248)), (1.0, 2.0, (254, 224, 144)),
    (2.0, 4.0, (253, 174, 97)), (4.0, 8.0, (244, 109, 67)),
    (8.0, 16.0, (215, 48, 39)), (16.0, np.inf, (165, 0, 38)),
]


#: The colour of pixels without a value: a dark grey that no disparity takes (the KITTI map
#: runs along the RGB cube's edges and its black-to-white diagonal plane through the colours
#: of (0, 0, 0), (0, 0, 1), ..., (1, 1, 1); a grey of 0.25 lies on none of its segments).
INVALID = (64, 64, 64)
#: What the pictures' labels say of it.
INVALID_NOTE = "grey: none"


def colorize_disparity(disparity: np.ndarray, max_disp: float | None = None) -> np.ndarray:
    """The KITTI colour map of a disparity map.

    Args:
        disparity: H x W in pixels, 0 (or less) = invalid.
        max_disp: the value mapped to the top of the scale (default: the map's maximum).

    Returns:
        H x W x 3 uint8 RGB; invalid pixels :data:`INVALID` grey (the map's 0 is black).
    """
    disparity = np.asarray(disparity, dtype=np.float64)
    valid = np.isfinite(disparity) & (disparity > 0)
    if max_disp is None:
        max_disp = float(disparity[valid].max()) if valid.any() else 1.0
    value = np.clip(np.where(valid, disparity, 0) / max(max_disp, 1e-6), 0, 1)
    weights = _KITTI_MAP[:-1, 3]
    bounds = np.concatenate([[0], np.cumsum(weights / weights.sum())])
    segment = np.clip(np.searchsorted(bounds, value, side="right") - 1, 0, len(weights) - 1)
    t = (value - bounds[segment]) / (bounds[segment + 1] - bounds[segment])
    colours = _KITTI_MAP[:, :3]
    rgb = colours[segment] * (1 - t[..., None]) + colours[segment + 1] * t[..., None]
    out = (rgb * 255 + 0.5).astype(np.uint8)
    out[~valid] = INVALID
    return out


def error_image(
    prediction: np.ndarray, gt: np.ndarray, gt_noc: np.ndarray | None = None,
    tau: tuple[float, float] = (3.0, 0.05),
) -> np.ndarray:
    """The KITTI error image: colour by min(err / 3 px, (err / gt) / 5%).

    Blue is small, red large; 1 on the scale is the D1 threshold. Pixels with no ground
    truth, or no prediction (not scored by the metrics either), are black; occluded pixels
    (ground truth in ``gt`` but not in ``gt_noc``) darker.

    Returns:
        H x W x 3 uint8 RGB.
    """
    gt = np.asarray(gt, dtype=np.float64)
    prediction = np.asarray(prediction, dtype=np.float64)
    valid = np.isfinite(gt) & (gt > 0) & np.isfinite(prediction) & (prediction > 0)
    error = np.abs(gt - prediction)
    scaled = np.minimum(error / tau[0], error / np.where(valid, gt, 1) / tau[1])
    rgb = np.zeros((*gt.shape, 3), dtype=np.float64)
    for low, high, colour in _ERROR_MAP:
        rgb[valid & (scaled >= low) & (scaled < high)] = colour
    if gt_noc is not None:
        occluded = valid & ~(np.asarray(gt_noc) > 0)
        rgb[occluded] *= 0.5
    return rgb.astype(np.uint8)


def stack_rows(*images: np.ndarray) -> np.ndarray:
    """Images of one width (H_i x W x 3 uint8 or float in [0, 1]) stacked vertically."""
    rows = [
        img if img.dtype == np.uint8 else (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)
        for img in images
    ]
    return np.concatenate(rows, axis=0)


def map_label(name: str, disparity: np.ndarray, dense: str = " dense") -> str:
    """A map panel's label: its name, its density, and what grey means where it has holes."""
    density = 100.0 * float((np.asarray(disparity) > 0).mean())
    if density >= 99.95:
        return f"{name} (100%{dense})"
    return f"{name} ({density:.0f}%{dense}; {INVALID_NOTE})"


def _label(panel: np.ndarray, text: str) -> np.ndarray:
    """``text`` in white on a dark box at the panel's top-left corner (a copy)."""
    import cv2

    panel = np.ascontiguousarray(panel).copy()
    font, scale = cv2.FONT_HERSHEY_SIMPLEX, 0.4
    (tw, th), base = cv2.getTextSize(text, font, scale, 1)
    while tw + 6 > panel.shape[1] and len(text) > 4:  # cut to the panel: labels never overlap
        text = text[:-4] + "..."
        (tw, th), base = cv2.getTextSize(text, font, scale, 1)
    cv2.rectangle(panel, (0, 0), (tw + 6, th + base + 4), (0, 0, 0), -1)
    cv2.putText(panel, text, (3, th + 3), font, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return panel


def comparison_sheet(image: np.ndarray, gt: np.ndarray, gt_noc: np.ndarray | None,
                     maps: dict[str, np.ndarray], max_disp: float | None = None,
                     legend: bool = True) -> np.ndarray:
    """One frame's disparity maps side by side with their errors, labelled.

    Rows: the image beside the ground truth, then for each of ``maps`` the map (KITTI colours,
    no value in grey) beside its error image (``error_image``; black where it has no value);
    with ``legend``, the error legend and the colour bar under them. Labels longer than their
    panel are cut.

    Args:
        image: H x W x 3 RGB (float in [0, 1] or uint8).
        gt, gt_noc: H x W ground truth (all and non-occluded; 0 = none).
        maps: name -> H x W disparity (0 = invalid), in row order.
        max_disp: top of the colour scale (default: the ground truth's maximum).

    Returns:
        (1 + len(maps)) H (+ the legend's rows) x 2 W x 3 uint8 RGB.
    """
    gt = np.asarray(gt, dtype=np.float64)
    for name, disparity in maps.items():
        if np.shape(disparity) != gt.shape:
            raise ValueError(f"{name}: a {np.shape(disparity)} map against {gt.shape} ground truth")
    if max_disp is None:
        valid = np.isfinite(gt) & (gt > 0)
        max_disp = float(gt[valid].max()) if valid.any() else None
    top = stack_rows(np.asarray(image))
    rows = [np.concatenate([_label(top, "image"),
                            _label(colorize_disparity(gt, max_disp), map_label("ground truth", gt, ""))], 1)]
    for name, disparity in maps.items():
        rows.append(np.concatenate([
            _label(colorize_disparity(disparity, max_disp), map_label(name, disparity, "")),
            _label(error_image(disparity, gt, gt_noc), f"{name} error"),
        ], 1))
    if legend:
        width = 2 * gt.shape[1]
        rows += [error_legend(width), colour_bar(width, max_disp or 1.0, "px")]
    return stack_rows(*rows)


def training_sheet(image: np.ndarray, proxy: np.ndarray, prediction: np.ndarray,
                   max_disp: float | None = None) -> np.ndarray:
    """A training sample at a glance: the image beside its proxy, the network's prediction
    beside its error against the proxy (KITTI error colours; black where there is no proxy).

    Args:
        image: H x W x 3 RGB (float in [0, 1] or uint8).
        proxy, prediction: H x W disparities (0 = none).
        max_disp: top of the colour scale (default: the larger of the two maps' maxima).

    Returns:
        2 H + 70 x 2 W x 3 uint8 RGB: the four panels over the error legend and the colour
        bar.
    """
    proxy, prediction = np.asarray(proxy, np.float64), np.asarray(prediction, np.float64)
    if max_disp is None:
        finite = [m[np.isfinite(m) & (m > 0)] for m in (proxy, prediction)]
        max_disp = max([float(v.max()) for v in finite if v.size] or [1.0])
    top = np.concatenate([_label(stack_rows(np.asarray(image)), "image"),
                          _label(colorize_disparity(proxy, max_disp), map_label("proxy", proxy, ""))], 1)
    bottom = np.concatenate([_label(colorize_disparity(prediction, max_disp), "prediction"),
                             _label(error_image(prediction, proxy), "error vs proxy")], 1)
    width = 2 * proxy.shape[1]
    return stack_rows(top, bottom, error_legend(width), colour_bar(width, max_disp, "px"))


def _text(canvas: np.ndarray, text: str, x: int, y: int, scale: float = 0.35) -> None:
    """Dark ``text`` on a light canvas, its baseline at (x, y), in place."""
    import cv2

    cv2.putText(canvas, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, scale, (20, 20, 20), 1,
                cv2.LINE_AA)


def colour_bar(width: int, top: float, unit: str = "px", height: int = 12,
               mark: float | None = None) -> np.ndarray:
    """The KITTI colour scale from 0 to ``top`` with ticks and ``unit``, ``width`` wide.

    Args:
        width: width of the picture (pixels).
        top: the value at the right end (the sheet's fixed scale).
        unit: the values' unit, written after the ticks.
        height: height of the colour strip; the labels add 16 px.
        mark: a value drawn as a black tick across the strip (e.g. the consensus's gamma).

    Returns:
        (height + 16) x width x 3 uint8 RGB on white.
    """
    import cv2

    values = np.linspace(1e-6, top, width)[None].repeat(height, 0)
    strip = colorize_disparity(values, top)
    labels = np.full((16, width, 3), 255, np.uint8)
    for tick in _ticks(0.0, top):
        if tick > top + 1e-9:
            continue
        x = int(round(tick / top * (width - 1))) if top > 0 else 0
        labels[:3, max(x - 0, 0):x + 1] = 0
        text = f"{tick:g}"
        (tw, _), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.35, 1)
        _text(labels, text, int(np.clip(x - tw // 2, 0, width - tw)), 13)
    if mark is not None and 0 <= mark <= top:
        x = int(round(mark / top * (width - 1)))
        strip[:, max(x - 1, 0):x + 1] = 0
    (uw, _), _ = cv2.getTextSize(unit, cv2.FONT_HERSHEY_SIMPLEX, 0.35, 1)
    labels[3:, width - uw - 4:] = 255
    _text(labels, unit, width - uw - 2, 13)
    return np.concatenate([strip, labels], 0)


def error_legend(width: int) -> np.ndarray:
    """The legend of :func:`error_image`: its ten colours and the error range of each, in
    units of the D1 threshold (3 px and 5% of the ground truth: 1 is the threshold).

    Returns:
        42 x width x 3 uint8 RGB on white: the colours, their lower bounds, and the unit.
    """
    import cv2

    legend = np.full((42, width, 3), 255, np.uint8)
    box = width / len(_ERROR_MAP)
    texts = [f"{low:.2g}+" if not np.isfinite(high) else f"{low:.2g}" for low, high, _ in _ERROR_MAP]
    widest = max(cv2.getTextSize(t, cv2.FONT_HERSHEY_SIMPLEX, 0.3, 1)[0][0] for t in texts)
    step = 1 if widest + 3 <= box else 2 if widest + 3 <= 2 * box else 3  # labels apart
    for i, (low, high, colour) in enumerate(_ERROR_MAP):
        x0, x1 = int(round(i * box)), int(round((i + 1) * box))
        legend[:12, x0:x1] = colour
        if i % step == 0 or i == len(_ERROR_MAP) - 1 and (i % step) * box > widest + 3:
            _text(legend, texts[i], x0 + 2, 24, 0.3)
    for caption in ("error / max(3 px, 5% of the truth): from 1 up, a D1 error",
                    "error / max(3 px, 5%): 1+ is a D1 error", "err / max(3px, 5%)"):
        if cv2.getTextSize(caption, cv2.FONT_HERSHEY_SIMPLEX, 0.3, 1)[0][0] + 4 <= width:
            break
    _text(legend, caption, 2, 38, 0.3)
    return legend


def frame_sheet(image: np.ndarray, prediction: np.ndarray, max_disp: float,
                gt: np.ndarray | None = None, gt_noc: np.ndarray | None = None,
                name: str = "prediction") -> np.ndarray:
    """One frame's prediction at a glance, on a fixed colour scale.

    Rows: the left image; the ground truth where there is one; the prediction (its density);
    where there is ground truth, the error image (the frame's D1) with its legend; the colour
    bar of the disparities from 0 to ``max_disp`` px. Every frame of a dataset drawn with the
    same ``max_disp`` shares one scale, so the sheets compare.

    Args:
        image: H x W x 3 RGB (float in [0, 1] or uint8).
        prediction: H x W disparity, px (0 = none).
        max_disp: top of the colour scale, px (the dataset's ``max_disp``).
        gt, gt_noc: H x W ground truth (all, non-occluded), 0 = none; None: not drawn.
        name: the prediction's label.

    Returns:
        uint8 RGB, W wide.
    """
    prediction = np.asarray(prediction, np.float64)
    width = prediction.shape[1]
    rows = [_label(stack_rows(np.asarray(image)), "left image")]
    if gt is not None:
        rows.append(_label(colorize_disparity(gt, max_disp), map_label("ground truth", gt)))
    rows.append(_label(colorize_disparity(prediction, max_disp), map_label(name, prediction)))
    if gt is not None:
        gt = np.asarray(gt, np.float64)
        valid = (gt > 0) & (prediction > 0)
        error = np.abs(gt - prediction)
        wrong = valid & (error > 3) & (error > 0.05 * gt)
        d1 = 100.0 * wrong.sum() / max(int(valid.sum()), 1)
        rows.append(_label(error_image(prediction, gt, gt_noc), f"error (D1 {d1:.1f}%)"))
        rows.append(error_legend(width))
    rows.append(colour_bar(width, max_disp, "px"))
    return stack_rows(*rows)


def save_disparity(path: str | os.PathLike, disparity: Any, max_disp: float | None = None) -> Path:
    """Write a disparity map as a picture, atomically: the KITTI colours (invalid pixels
    black) above the colour bar of their scale.

    Args:
        path: the PNG to write.
        disparity: H x W in pixels (a numpy array, or a tensor with single-element leading
            dimensions), 0 = invalid.
        max_disp: the top of the scale, px (default: the map's largest value).

    Returns:
        ``path``.
    """
    from revlight.data.io import write_image

    array = np.asarray(disparity.detach().cpu() if hasattr(disparity, "detach") else disparity,
                       np.float64)
    if array.ndim > 2 and all(n == 1 for n in array.shape[:-2]):
        array = array.reshape(array.shape[-2:])
    if array.ndim != 2:
        raise ValueError(f"a disparity map is H x W, got shape {array.shape}")
    valid = np.isfinite(array) & (array > 0)
    top = float(max_disp) if max_disp is not None else (
        float(array[valid].max()) if valid.any() else 1.0)
    picture = stack_rows(colorize_disparity(array, top), colour_bar(array.shape[1], top, "px"))
    return write_image(path, picture)


def variance_sheet(image: np.ndarray, consensus: np.ndarray, variance: np.ndarray,
                   max_disp: float, gamma: float | None = None) -> np.ndarray:
    """A consensus at a glance: the image, the consensus proxy (0 .. ``max_disp`` px) and the
    variance of the inferences on a fixed scale (0 .. 4 gamma px^2, gamma marked on its bar:
    the pixels left of it are kept).

    Returns:
        uint8 RGB, W wide.
    """
    variance = np.asarray(variance, np.float64)
    width = variance.shape[1]
    top = 4.0 * gamma if gamma and np.isfinite(gamma) else max(float(variance.max()), 1e-3)
    return stack_rows(
        _label(stack_rows(np.asarray(image)), "image"),
        _label(colorize_disparity(consensus, max_disp), map_label("consensus", consensus)),
        colour_bar(width, max_disp, "px"),
        _label(colorize_disparity(np.clip(variance, 1e-6, None), top), "variance"),
        colour_bar(width, top, "px^2", mark=gamma if gamma and np.isfinite(gamma) else None),
    )


def _ticks(low: float, high: float, count: int = 5) -> np.ndarray:
    """About ``count`` round tick values covering [low, high]."""
    span = max(high - low, 1e-9)
    raw = span / max(count - 1, 1)
    step = 10 ** np.floor(np.log10(raw))
    step *= min((m for m in (1, 2, 2.5, 5, 10) if m * step >= raw), default=10)
    return np.arange(np.floor(low / step) * step, high + step * 0.5, step)
