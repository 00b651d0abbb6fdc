"""``task=evaluate``: score disparity maps against a dataset's ground truth.

Reads ``predictions=DIR`` (``<id>.png``, 16-bit x256, 0 = invalid, one per sample of
``data.split``), and writes ``metrics.json`` and ``metrics.md`` under ``output_dir``, and
prints the table. With ``task.save_viz=true`` it also writes, per frame, the colour-mapped
prediction and the KITTI error image under ``output_dir/viz/``.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np
import torch

from revlight.data import io
from revlight.data.datasets.base import size_error
from revlight.data.io import DataError
from revlight.data.module import dataset_from_config
from revlight.tasks.common import output_dir, progress, write_metrics

log = logging.getLogger("revlight")


def read_prediction(folder: Path, sample_id: str, size: tuple[int, int]) -> torch.Tensor:
    """The prediction of one frame as 1 x 1 x H x W, checked against the frame's size."""
    path = folder / f"{sample_id}.png"
    if not path.is_file():
        raise DataError(path, f"no prediction for frame '{sample_id}' in {folder}")
    disparity = io.read_disparity(path)
    if disparity.shape != tuple(size):
        raise size_error(path, disparity.shape, f"the frame's {size[1]}x{size[0]}")
    return torch.from_numpy(disparity)[None, None]


def evaluate_folder(
    dataset: Any, predictions: Path, out: Path | None = None, save_viz: bool = False,
    per_image: bool = True, max_depth: float = 80.0,
) -> dict[str, dict[str, float]]:
    """Metrics of the predictions in ``predictions`` over every frame of ``dataset``.

    Returns:
        ``{region: {metric: value}}`` for regions ``all``, ``noc`` and ``obj`` where the
        dataset has them; depth metrics join each region when the calibration is known.
    """
    from revlight.metrics import DepthMetrics, RegionMetrics

    if not predictions.is_dir():
        raise DataError(predictions, "predictions folder not found")
    # One process reads every file: no sync with other DDP processes (which may have exited).
    disparity_metrics = RegionMetrics(per_image=per_image, sync_on_compute=False)
    depth_metrics: dict[str, DepthMetrics] = {}
    for sample in progress((dataset[i] for i in range(len(dataset))), len(dataset), "evaluate"):
        meta = sample["meta"]
        if "gt" not in sample:
            raise DataError(dataset.root, f"{dataset.name} split '{dataset.split}' has no "
                                          f"ground truth to evaluate against")
        gt = sample["gt"][None]
        gt_noc = sample["gt_noc"][None] if "gt_noc" in sample else None
        obj = sample["obj"][None] if "obj" in sample else None
        pred = read_prediction(predictions, meta["id"], gt.shape[-2:])
        disparity_metrics.update(pred, gt, gt_noc=gt_noc, obj=obj)
        if meta["focal"] > 0 and meta["baseline"] > 0:
            # The same regions as the disparity metrics: (region, ground truth, mask).
            for region, target, mask in (("all", gt, None), ("noc", gt_noc, None),
                                         ("obj", gt, obj)):
                if target is None or (region == "obj" and mask is None):
                    continue
                metric = depth_metrics.setdefault(region, DepthMetrics(
                    per_image=per_image, max_depth=max_depth, sync_on_compute=False))
                metric.update(pred, target, meta["focal"], meta["baseline"], region=mask)
        if save_viz and out is not None:
            save_frame_viz(out / "viz", meta["id"], pred[0, 0].numpy(), gt[0, 0].numpy(),
                           None if gt_noc is None else gt_noc[0, 0].numpy())
    results = disparity_metrics.compute()
    for region, metric in depth_metrics.items():
        results[region].update(metric.compute())
    return results


def save_frame_viz(folder: Path, sample_id: str, pred: np.ndarray, gt: np.ndarray,
                   gt_noc: np.ndarray | None) -> None:
    """``<id>_disp.png`` (KITTI colours, scaled to the ground truth's range) and
    ``<id>_error.png`` (KITTI error image)."""
    from revlight.viz import colorize_disparity, error_image

    top = float(gt[gt > 0].max()) if (gt > 0).any() else None
    io.write_image(folder / f"{sample_id}_disp.png", colorize_disparity(pred, top))
    io.write_image(folder / f"{sample_id}_error.png", error_image(pred, gt, gt_noc))


def evaluate(cfg: Any) -> dict[str, dict[str, float]]:
    """The task: evaluate ``predictions`` (a folder) on ``data`` and write the metrics."""
    from revlight.metrics import format_table

    if cfg.get("predictions") is None and cfg.get("ckpt") is None:
        raise DataError(Path("."), "task=evaluate needs predictions=DIR (a folder of <id>.png) "
                                   "or ckpt=PATH (a stereo network to run first)")
    out = output_dir(cfg)
    dataset = dataset_from_config(cfg.data)
    predictions = cfg.get("predictions")
    if predictions is None:  # run the checkpoint's network first (resumable)
        from revlight.tasks.predict import dataset_pairs, load_model, write_predictions
        from revlight.tasks.proxies import resolve_device

        device = resolve_device(cfg.task.device)
        write_predictions(load_model(cfg).to(device), dataset_pairs(dataset), len(dataset), out,
                          device)
        predictions = out / "predictions"
    results = evaluate_folder(dataset, Path(predictions), out, bool(cfg.task.save_viz),
                              bool(cfg.task.per_image), float(cfg.task.max_depth))
    table = format_table(results)
    write_metrics(out, results, table)
    print(f"{dataset.name} {dataset.split}: {len(dataset)} frames, predictions "
          f"{predictions}\n\n{table}")
    log.info("wrote %s", out / "metrics.json")
    return results
