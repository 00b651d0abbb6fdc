"""What the tasks that score disparity maps share: reading a folder of predictions, the
metrics of every frame of a dataset (in Lightning's predict loop, split between processes,
or in this process alone), and each frame's picture.

``task=evaluate`` scores a folder or a checkpoint's predictions, ``task=distill`` and
``task=proxies`` their own outputs, ``task=predict`` draws the same pictures.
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
from revlight.tasks.common import progress
from revlight.tasks.frames import FrameModule, predict_frames

log = logging.getLogger("revlight")


def read_prediction(folder: Path, sample_id: str, size: tuple[int, int]) -> torch.Tensor:
    """The prediction of one frame (``<id>.png``, else ``<id>.pfm``) as 1 x 1 x H x W, checked
    against the frame's size."""
    path = folder / f"{sample_id}.png"
    if not path.is_file() and (folder / f"{sample_id}.pfm").is_file():
        path = folder / f"{sample_id}.pfm"
    if not path.is_file():
        raise DataError(path, f"no prediction for frame '{sample_id}' in {folder}")
    disparity = io.read_disparity(path)
    if disparity.shape != tuple(size):
        raise size_error(path, disparity.shape, f"the frame's {size[1]}x{size[0]}")
    return torch.from_numpy(disparity)[None, None]


class EvaluateModule(FrameModule):
    """The predict step of ``task=evaluate``: one frame's prediction -> metric updates.

    The prediction is read from ``predictions/<id>.png``; with a ``model``, a frame without
    one is predicted first (and written there). Each process updates its metrics with its own
    frames; :meth:`compute` sums them over all processes.

    Args:
        predictions: the folder of ``<id>.png`` predictions.
        calibrated: the dataset has focal length and baseline: depth metrics too.
        regions: the dataset's disparity regions (``all`` and, where it has them, ``noc``,
            ``obj``), which the depth metrics measure too.
        model: the stereo network to run where a prediction is missing (None: an error).
        out, save_viz: the task's output folder, and whether to write the sheets of
            :func:`save_frame_viz` there.
        per_image, max_depth, protocol: see :class:`revlight.metrics.DepthMetrics`
            (``protocol``: ``network``, every ground-truth pixel counts, or ``proxy``).
        baseline: the baseline (m) of the depth metrics instead of the calibration's (None).
        sync: sum the metrics over the processes when computed (False: this process's
            frames alone, as when one process scores every frame).
        overwrite: with a ``model``, predict every frame again, even one with a prediction.
    """

    def __init__(self, predictions: Path, calibrated: bool, regions: tuple[str, ...] = ("all",),
                 model: torch.nn.Module | None = None, out: Path | None = None,
                 save_viz: bool = False, per_image: bool = True, max_depth: float = 80.0,
                 sync: bool = True, viz_max_disp: float = 192.0,
                 protocol: str = "network", baseline: float | None = None,
                 overwrite: bool = False) -> None:
        super().__init__()
        from revlight.metrics import DepthMetrics, RegionMetrics

        self.overwrite, self.scale_warned = overwrite, False
        self.predictions, self.model, self.out, self.save_viz = predictions, model, out, save_viz
        self.viz_max_disp = float(viz_max_disp)
        self.protocol, self.baseline = protocol, baseline
        self.disparity = RegionMetrics(per_image=per_image, protocol=protocol, sync_on_compute=sync)
        self.depth = torch.nn.ModuleDict(
            {region: DepthMetrics(per_image=per_image, max_depth=max_depth, protocol=protocol,
                                  sync_on_compute=sync)
             for region in regions} if calibrated else {})
        if model is not None:
            model.eval()

    def warn_of_scale(self, batch: dict[str, Any], pred: torch.Tensor, sample_id: str) -> None:
        """Warn, once, where a PNG prediction fits its images far better at another scale
        (:func:`revlight.data.scale.stored_scale`): a network's output may be wrong in any
        way, so it is scored as it is, but a folder written x512 should not pass unnoticed."""
        from revlight.data.scale import scale_message, stored_scale

        if not (self.predictions / f"{sample_id}.png").is_file():
            return
        image = lambda key: batch[key][0].permute(1, 2, 0).float().cpu().numpy()  # noqa: E731
        found = stored_scale(image("left"), image("right"), pred[0, 0].float().cpu().numpy())
        if found is not None:
            self.scale_warned = True
            log.warning("%s: %s (the prediction is scored as it is; the other files of %s are "
                        "not checked again)", self.predictions / f"{sample_id}.png",
                        scale_message(found, output=True), self.predictions)

    def predict_step(self, batch: dict[str, Any], batch_idx: int) -> dict[str, Any]:
        meta = batch["meta"]
        sample_id = meta["id"][0]
        gt = batch["gt"]
        gt_noc, obj = batch.get("gt_noc"), batch.get("obj")
        done = False
        if self.model is not None and (self.overwrite
                                       or not (self.predictions / f"{sample_id}.png").is_file()):
            from revlight.backbones.module import predict_pair

            disparity = predict_pair(self.model, batch["left"], batch["right"])
            io.write_disparity(self.predictions / f"{sample_id}.png",
                               disparity[0, 0].float().cpu().numpy())
            done = True
        # measured as stored (1/256 px steps), whichever run wrote it
        pred = read_prediction(self.predictions, sample_id, gt.shape[-2:]).to(gt.device)
        if not self.scale_warned:
            self.warn_of_scale(batch, pred, sample_id)
        weight = float(meta["weight"][0]) if "weight" in meta else 1.0
        self.disparity.update(pred, gt, gt_noc=gt_noc, obj=obj, weight=weight)
        focal, baseline = float(meta["focal"][0]), float(meta["baseline"][0])
        if self.baseline and baseline > 0:
            baseline = self.baseline  # the evaluation's own (the authors' KITTI code: 0.54 m)
        if focal > 0 and baseline > 0:
            # the same regions as the disparity metrics: (ground truth, mask) of each
            targets = {"all": (gt, None), "noc": (gt_noc, None), "obj": (gt, obj)}
            for region, metric in self.depth.items():
                target, mask = targets[region]
                metric.update(pred, target, focal, baseline, region=mask)
        if self.save_viz and self.out is not None:
            save_frame_viz(self.out / "viz" / f"{sample_id}.png", batch, pred, self.viz_max_disp)
        return {"id": sample_id, "done": done}

    def compute(self) -> dict[str, Any]:
        """``{"protocol": ..., region: {metric: value}}`` over every process's frames (a
        collective call)."""
        from revlight.metrics import with_protocol

        results = self.disparity.compute()
        for region, metric in self.depth.items():
            results[region].update(metric.compute())
        return with_protocol(results, self.protocol)


def evaluation_module(dataset: Any, predictions: Path, **kwargs: Any) -> EvaluateModule:
    """An :class:`EvaluateModule` for ``dataset``, its regions and calibration read off its
    first frame; a dataset without ground truth, or a missing ``predictions`` folder where
    no ``model`` makes them, is an error."""
    if kwargs.get("model") is None and not predictions.is_dir():
        raise DataError(predictions, "predictions folder not found")
    first = dataset[0] if len(dataset) else {}
    if "gt" not in first:
        raise DataError(dataset.root, f"{dataset.name} split '{dataset.split}' has no "
                                      f"ground truth to evaluate against")
    regions = ("all", *(r for r, key in (("noc", "gt_noc"), ("obj", "obj")) if key in first))
    meta = first["meta"]
    calibrated = float(meta["focal"]) > 0 and float(meta["baseline"]) > 0
    return EvaluateModule(predictions, calibrated, regions, **kwargs)


def score_folder(dataset: Any, predictions: Path, protocol: str = "network") -> dict[str, Any]:
    """The metrics of the predictions in ``predictions`` over every frame of ``dataset``, in
    this process alone (no Trainer, no synchronisation: for a process that scores files the
    others have written, as ``task=distill`` does after its frames), under ``protocol``."""
    from torch.utils.data import default_collate

    module = evaluation_module(dataset, predictions, sync=False, protocol=protocol)
    with torch.no_grad():
        for i in progress(range(len(dataset)), len(dataset), "evaluate"):
            module.predict_step(default_collate([dataset[i]]), i)
    return module.compute()


def evaluate_folder(
    cfg: Any, dataset: Any, predictions: Path, out: Path, **kwargs: Any,
) -> tuple[Any, dict[str, dict[str, float]]]:
    """Metrics of the predictions in ``predictions`` over every frame of ``dataset``, the
    frames split between ``cfg.trainer``'s processes.

    Args:
        kwargs: forwarded to :class:`EvaluateModule` (``model``, ``save_viz``, ...).

    Returns:
        The Trainer, and ``{region: {metric: value}}`` for regions ``all``, ``noc`` and
        ``obj`` where the dataset has them; depth metrics join each region when the
        calibration is known. Every process returns the same metrics.
    """
    module = evaluation_module(dataset, predictions, out=out, **kwargs)
    trainer, _, _ = predict_frames(cfg, module, dataset, out, "evaluate")
    return trainer, module.compute()


def save_frame_viz(path: Path, batch: dict[str, Any], pred: torch.Tensor, max_disp: float,
                   name: str = "prediction") -> None:
    """The frame's sheet (``revlight.viz.frame_sheet``: image, ground truth where the batch has
    it, prediction, error and legend, colour bar from 0 to ``max_disp`` px) at ``path``."""
    from revlight.viz import frame_sheet

    def plane(key: str) -> np.ndarray | None:
        value = batch.get(key)
        return None if value is None else value[0, 0].float().cpu().numpy()

    image = batch["left"][0].permute(1, 2, 0).float().cpu().numpy()
    io.write_image(path, frame_sheet(image, pred[0, 0].float().cpu().numpy(), max_disp,
                                     plane("gt"), plane("gt_noc"), name))


def viz_scale(cfg: Any, model: Any = None) -> float:
    """The fixed top of the pictures' disparity scale: ``viz.max_disp`` where set, else the
    network's ``max_disp``, else the dataset's, else KITTI's 192 px."""
    chosen = (cfg.get("viz") or {}).get("max_disp")
    if chosen is not None:
        if isinstance(chosen, bool) or not isinstance(chosen, (int, float)) or chosen <= 0:
            raise ValueError(f"viz.max_disp must be a number of pixels > 0, got {chosen!r}")
        return float(chosen)
    value = getattr(model, "max_disp", None) or (cfg.get("data") or {}).get("max_disp")
    return float(value or 192)
