"""The one batch contract that datasets produce and Lightning modules consume.

A sample is a dict with these keys (absent keys mean the dataset has no such data; within one
dataset every sample has the same keys, so the default collate stacks them):

| key | shape (sample) | meaning |
|---|---|---|
| ``left``, ``right`` | 3 x H x W float32 in [0, 1] | the rectified pair, RGB |
| ``gt`` | 1 x H x W float32 | ground-truth disparity, all pixels (KITTI disp_occ); 0 = none |
| ``gt_noc`` | 1 x H x W float32 | ground truth on non-occluded pixels only |
| ``obj`` | 1 x H x W bool | foreground objects (KITTI obj_map > 0) |
| ``lidar`` | 1 x H x W float32 | sparse LiDAR disparity; 0 = no point |
| ``proxy`` | 1 x H x W float32 | proxy disparity of the left view (training labels); 0 = none |
| ``proxy_right`` | 1 x H x W float32 | proxy disparity of the right view, when available |
| ``meta`` | dict | ``id`` (str), ``dataset`` (str), ``split`` (str), ``focal`` (px, float; 0 when unknown), ``baseline`` (m, float; 0 when unknown), ``height``, ``width`` (original size) |

Batched, every tensor gains a leading B and ``meta`` values become lists or tensors of B.
"""

from __future__ import annotations

from typing import Any, TypedDict

import torch
from torch import Tensor

IMAGE_KEYS = ("left", "right")
DISPARITY_KEYS = ("gt", "gt_noc", "lidar", "proxy", "proxy_right")
MASK_KEYS = ("obj",)
META_KEYS = ("id", "dataset", "split", "focal", "baseline", "height", "width")


class Meta(TypedDict):
    id: str
    dataset: str
    split: str
    focal: float
    baseline: float
    height: int
    width: int


class Sample(TypedDict, total=False):
    left: Tensor
    right: Tensor
    gt: Tensor
    gt_noc: Tensor
    obj: Tensor
    lidar: Tensor
    proxy: Tensor
    proxy_right: Tensor
    meta: Meta


def check_sample(sample: dict[str, Any], batched: bool = False) -> None:
    """Check a sample (or a batch, ``batched=True``) against the contract.

    Raises:
        ValueError: a missing or misshapen key, naming it, its shape and the sample's id.
    """
    lead = 1 if batched else 0
    meta = sample.get("meta")
    name = f"sample {meta.get('id')!r}" if isinstance(meta, dict) else "sample"
    for key in ("left", "right", "meta"):
        if key not in sample:
            raise ValueError(f"{name} has no '{key}'")
    missing = [k for k in META_KEYS if k not in meta]
    if missing:
        raise ValueError(f"{name}: meta lacks {', '.join(missing)}")
    left = sample["left"]
    if left.dim() != 3 + lead or left.shape[lead] != 3:
        raise ValueError(f"{name}: left must be {'B x ' * lead}3 x H x W, got {tuple(left.shape)}")
    size = tuple(left.shape[lead + 1:])
    for key, tensor in sample.items():
        if key == "meta":
            continue
        if not isinstance(tensor, Tensor):
            raise ValueError(f"{name}: '{key}' must be a tensor, got {type(tensor).__name__}")
        channels = 3 if key in IMAGE_KEYS else 1
        if tensor.dim() != 3 + lead or tensor.shape[lead] != channels or tuple(
            tensor.shape[lead + 1:]
        ) != size:
            raise ValueError(
                f"{name}: '{key}' must be {'B x ' * lead}{channels} x {size[0]} x {size[1]}, "
                f"got {tuple(tensor.shape)}"
            )
        expected = torch.bool if key in MASK_KEYS else torch.float32
        if tensor.dtype != expected:
            raise ValueError(f"{name}: '{key}' must be {expected}, got {tensor.dtype}")
        if key not in IMAGE_KEYS and key not in MASK_KEYS and key not in DISPARITY_KEYS:
            raise ValueError(f"{name}: unknown key '{key}'")


def check_batch(batch: dict[str, Any]) -> None:
    """Check a collated batch against the contract (see :func:`check_sample`)."""
    check_sample(batch, batched=True)
