"""Matchers backed by OpenCV: cv2.StereoSGBM and cv2.StereoBM.

OpenCV returns fixed-point disparities (x16) for the left view only and no cost volume. The
right view's disparities come from matching the mirrored pair: mirrored, the right image is
a left view and the left image its right view; the result is mirrored back.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import torch
from torch import Tensor

import revlight

_SGBM_MODES = {
    "sgbm": cv2.STEREO_SGBM_MODE_SGBM,
    "hh": cv2.STEREO_SGBM_MODE_HH,
    "sgbm_3way": cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    "hh4": cv2.STEREO_SGBM_MODE_HH4,
}


class _OpenCVMatcher(revlight.Matcher):
    """Runs an OpenCV matcher on each pair of a batch, for both views."""

    grey = False

    def __init__(self, max_disp: int = 192, block_size: int = 5) -> None:
        super().__init__(max_disp)
        if block_size < 1 or block_size % 2 == 0:
            raise ValueError(f"block_size must be a positive odd integer, got {block_size}")
        self.block_size = block_size
        # OpenCV searches a multiple of 16 candidates; values above max_disp are dropped.
        self.num_disparities = 16 * math.ceil((max_disp + 1) / 16)

    def _create(self, channels: int):  # pragma: no cover - abstract
        raise NotImplementedError

    def cost_volume(self, left: Tensor, right: Tensor) -> Tensor:
        raise NotImplementedError(
            f"{type(self).__name__} wraps OpenCV, which exposes no cost volume; use the "
            f"disparities of matcher(left, right) or a matcher with costs"
        )

    def _to_uint8(self, image: Tensor) -> np.ndarray:
        array = (image.detach().float().clamp(0, 1) * 255 + 0.5).to(torch.uint8)
        array = array.permute(1, 2, 0).cpu().numpy()
        if self.grey and array.shape[2] == 3:
            return cv2.cvtColor(array, cv2.COLOR_RGB2GRAY)
        return array[:, :, 0] if array.shape[2] == 1 else array

    def _match(self, stereo, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        fixed = stereo.compute(np.ascontiguousarray(left), np.ascontiguousarray(right))
        disparity = fixed.astype(np.float32) / 16.0
        disparity[(disparity < 0) | (disparity > self.max_disp)] = 0.0
        return disparity

    def __call__(self, left: Tensor, right: Tensor) -> revlight.Matching:
        """Match a pair B x 3 x H x W in [0, 1]; returns both views' disparities, no cost."""
        revlight.check_pair(left, right)
        width = left.shape[-1]
        if width <= self.num_disparities:
            raise ValueError(
                f"{type(self).__name__} needs images wider than its {self.num_disparities} "
                f"searched disparities, got width {width}; lower max_disp"
            )
        stereo = self._create(1 if self.grey else left.shape[1])
        lefts, rights = [], []
        for b in range(left.shape[0]):
            l_img, r_img = self._to_uint8(left[b]), self._to_uint8(right[b])
            lefts.append(self._match(stereo, l_img, r_img))
            mirrored = self._match(stereo, r_img[:, ::-1], l_img[:, ::-1])
            rights.append(mirrored[:, ::-1])
        as_tensor = lambda maps: torch.from_numpy(np.stack(maps)[:, None].copy()).to(left.device)  # noqa: E731
        return revlight.Matching(as_tensor(lefts), as_tensor(rights), cost=None)


class OpenCVSGBM(_OpenCVMatcher):
    """cv2.StereoSGBM on the colour pair.

    Args:
        max_disp: largest disparity kept.
        block_size: matched block side (odd).
        p1, p2: smoothness penalties; None gives 8 and 32 x channels x block_size^2.
        disp12_max_diff: OpenCV's own left-right check in pixels (-1: off).
        pre_filter_cap, uniqueness_ratio, speckle_window_size, speckle_range: as in OpenCV.
        mode: ``sgbm``, ``hh``, ``sgbm_3way`` or ``hh4``.
    """

    def __init__(
        self,
        max_disp: int = 192,
        block_size: int = 5,
        p1: int | None = None,
        p2: int | None = None,
        disp12_max_diff: int = -1,
        pre_filter_cap: int = 63,
        uniqueness_ratio: int = 10,
        speckle_window_size: int = 100,
        speckle_range: int = 2,
        mode: str = "sgbm",
    ) -> None:
        super().__init__(max_disp, block_size)
        if mode not in _SGBM_MODES:
            raise ValueError(f"unknown SGBM mode '{mode}'; known: {', '.join(_SGBM_MODES)}")
        self.p1, self.p2 = p1, p2
        self.disp12_max_diff = disp12_max_diff
        self.pre_filter_cap = pre_filter_cap
        self.uniqueness_ratio = uniqueness_ratio
        self.speckle_window_size = speckle_window_size
        self.speckle_range = speckle_range
        self.mode = mode

    def _create(self, channels: int):
        area = channels * self.block_size**2
        return cv2.StereoSGBM_create(
            minDisparity=0,
            numDisparities=self.num_disparities,
            blockSize=self.block_size,
            P1=self.p1 if self.p1 is not None else 8 * area,
            P2=self.p2 if self.p2 is not None else 32 * area,
            disp12MaxDiff=self.disp12_max_diff,
            preFilterCap=self.pre_filter_cap,
            uniquenessRatio=self.uniqueness_ratio,
            speckleWindowSize=self.speckle_window_size,
            speckleRange=self.speckle_range,
            mode=_SGBM_MODES[self.mode],
        )


class OpenCVBM(_OpenCVMatcher):
    """cv2.StereoBM on grey images.

    Args:
        max_disp: largest disparity kept.
        block_size: matched block side (odd, 5..255).
        pre_filter_cap, texture_threshold, uniqueness_ratio, speckle_window_size,
            speckle_range: as in OpenCV.
    """

    grey = True

    def __init__(
        self,
        max_disp: int = 192,
        block_size: int = 15,
        pre_filter_cap: int = 31,
        texture_threshold: int = 10,
        uniqueness_ratio: int = 15,
        speckle_window_size: int = 100,
        speckle_range: int = 32,
    ) -> None:
        super().__init__(max_disp, block_size)
        if not 5 <= block_size <= 255:
            raise ValueError(f"StereoBM needs block_size in 5..255, got {block_size}")
        self.pre_filter_cap = pre_filter_cap
        self.texture_threshold = texture_threshold
        self.uniqueness_ratio = uniqueness_ratio
        self.speckle_window_size = speckle_window_size
        self.speckle_range = speckle_range

    def _create(self, channels: int):
        stereo = cv2.StereoBM_create(numDisparities=self.num_disparities, blockSize=self.block_size)
        stereo.setPreFilterCap(self.pre_filter_cap)
        stereo.setTextureThreshold(self.texture_threshold)
        stereo.setUniquenessRatio(self.uniqueness_ratio)
        stereo.setSpeckleWindowSize(self.speckle_window_size)
        stereo.setSpeckleRange(self.speckle_range)
        return stereo
