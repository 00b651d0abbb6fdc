"""LiDAR proxies: the projected scan, raw or filtered against a stereo estimate."""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor

from revlight.proxies.traditional import _component


class LidarProxy:
    """The sparse LiDAR disparity of each sample (``lidar``), raw or filtered.

    A LiDAR sees behind foreground edges from its own viewpoint, so some of its points land
    on the wrong surface in the camera. Filtering drops the points whose disparity differs
    from a stereo estimate by more than ``threshold`` pixels, and those where the stereo
    estimate is invalid.

    Args:
        matcher: None for raw points, or a matcher (built or its config) giving the stereo
            estimate to filter against.
        threshold: largest disagreement kept, pixels.
    """

    def __init__(self, matcher: Any = None, threshold: float = 3.0) -> None:
        self.matcher = _component("matcher", matcher)
        self.threshold = threshold

    @torch.no_grad()
    def __call__(self, batch: dict[str, Any]) -> Tensor:
        if "lidar" not in batch:
            raise ValueError(f"proxy=lidar needs LiDAR points, but the dataset "
                             f"'{batch['meta']['dataset'][0]}' has none")
        lidar = batch["lidar"]
        if self.matcher is None:
            return lidar
        stereo = self.matcher(batch["left"], batch["right"]).disparity
        keep = (lidar > 0) & (stereo > 0) & ((lidar - stereo).abs() <= self.threshold)
        return torch.where(keep, lidar, torch.zeros_like(lidar))
