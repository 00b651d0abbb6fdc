"""``task=check_data``: find what is wrong with a dataset folder before a long run does.

Reports, one line per problem and each naming its file: missing images of a pair,
left/right size mismatches, unreadable or corrupt files, ground truth whose size differs from
its image, disparity PNGs whose values betray another encoding than x256 (x1, x16, x65536),
and those (ground truth, LiDAR) that the frame's images fit far better at another scale
(x128, x512: :mod:`revlight.data.scale`). Writes ``check_data.json`` under ``output_dir``; exits with status 1 when anything is
wrong.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from revlight.data import io
from revlight.data.datasets.base import Frame, StereoDataset, map_size_error, pair_size_error
from revlight.data.io import DataError
from revlight.data.scale import scale_message, stored_scale
from revlight.data.module import dataset_from_config
from revlight.tasks.common import output_dir, progress

#: Disparity maps whose 99.5th percentile is below this share of the image width look x16.
X16_WIDTH_SHARE = 0.02


def encoding_problem(disparity: np.ndarray, width: int) -> str | None:
    """What a decoded x256 disparity map's values say about its encoding, or None if plausible.

    Args:
        disparity: H x W as decoded with the x256 convention (0 = invalid).
        width: its image's width in pixels (disparities are a share of it).
    """
    valid = disparity > 0
    if not valid.any():
        return None
    raw = np.round(disparity[valid] * io.PNG16_SCALE)
    saturated = float((raw >= 65535).mean())
    if saturated > 0.01:
        return (f"{100 * saturated:.1f}% of the values are saturated at 65535: stored with a "
                f"scale above 256 (x65536?); expected round(disparity * 256)")
    top = float(np.percentile(disparity[valid], 99.5))
    if top < 1.0:
        return (f"values reach only {top:.3f} px once divided by 256: stored unscaled (x1?); "
                f"expected round(disparity * 256)")
    if top < X16_WIDTH_SHARE * width:
        return (f"values reach only {top:.2f} px once divided by 256, implausibly small for an "
                f"image {width} px wide: stored x16 (OpenCV's fixed point?); expected "
                f"round(disparity * 256)")
    if top > width:
        return (f"values reach {top:.0f} px, more than the image width ({width} px): stored "
                f"with a scale above 256?")
    return None


def check_frame(frame: Frame) -> list[DataError]:
    """Every problem of one frame's files."""
    problems: list[DataError] = []
    images = {}
    for view in ("left", "right"):
        try:
            images[view] = io.read_image(getattr(frame, view))
        except DataError as exc:
            problems.append(exc)
    size = None
    if len(images) == 2:
        left, right = images["left"], images["right"]
        mismatch = pair_size_error(frame, left.shape, right.shape)
        if mismatch is not None:
            problems.append(mismatch)
        size = left.shape[:2]
    elif "left" in images:
        size = images["left"].shape[:2]
    for key in ("gt", "gt_noc", "lidar"):
        path = getattr(frame, key)
        if path is None:
            continue
        try:
            disparity = io.read_disparity(path)
        except DataError as exc:
            problems.append(exc)
            continue
        mismatch = None if size is None else map_size_error(path, disparity.shape, size)
        if mismatch is not None:
            problems.append(mismatch)
        if path.suffix.lower() == ".png" and key != "lidar" and size is not None:
            problem = encoding_problem(disparity, size[1])
            if problem:
                problems.append(DataError(path, problem))
                continue
        if path.suffix.lower() == ".png" and mismatch is None and len(images) == 2:
            # the scales the values alone cannot betray (x128: half the truth)
            found = stored_scale(images["left"], images["right"], disparity)
            if found is not None:
                problems.append(DataError(path, scale_message(found)))
    return problems


def check_dataset(dataset: StereoDataset) -> list[DataError]:
    """Every problem of every frame of a dataset split."""
    problems: list[DataError] = []
    for frame in progress(dataset.frames, len(dataset.frames), "check_data"):
        problems.extend(check_frame(frame))
    return problems


def check_data(cfg: Any) -> list[str]:
    """The task: check ``data`` (its ``split``), print the problems, exit 1 if any."""
    out = output_dir(cfg)
    try:
        dataset = dataset_from_config(cfg.data)
    except DataError as exc:
        problems, frames = [exc], 0
    else:
        problems, frames = check_dataset(dataset), len(dataset)
    lines = [str(p) for p in problems]
    report = {"root": str(cfg.data.root), "split": cfg.data.get("split"), "frames": frames,
              "problems": [{"file": str(p.path), "problem": p.problem} for p in problems]}
    io.atomic_write_text(out / "check_data.json", json.dumps(report, indent=2) + "\n")
    for line in lines:
        print(line)
    print(f"checked {frames} frame(s) of {cfg.data.name} under {cfg.data.root}: "
          f"{len(problems)} problem(s)")
    if problems:
        sys.exit(1)
    return lines
