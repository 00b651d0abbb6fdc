"""Pictures of disparity maps: the KITTI colour map and the KITTI error image."""

from __future__ import annotations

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


def colorize_disparity(disparity: np.ndarray, max_disp: float | None = None) -> np.ndarray:
    """The KITTI colour map of a disparity map.

    Args:
        disparity: H x W in pixels, 0 (or less) = invalid.
        max_disp: the value mapped to the top of the scale (default: the map's maximum).

    Returns:
        H x W x 3 uint8 RGB; invalid pixels black.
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
    rgb[~valid] = 0
    return (rgb * 255 + 0.5).astype(np.uint8)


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
