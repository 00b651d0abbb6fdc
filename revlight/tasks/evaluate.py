"""``task=evaluate``: score disparity maps against a dataset's ground truth.

Reads ``predictions=DIR`` (``<id>.png``, 16-bit x256, 0 = invalid, one per sample of
``data.split``), and writes ``metrics.json`` and ``metrics.md`` under ``output_dir``, and
prints the table. With ``task.save_viz=true`` it also writes, per frame, a sheet under
``output_dir/viz/<id>.png``: the image, the ground truth, the prediction, the KITTI error image
with its legend, and the colour bar, every frame on one scale (the network's ``max_disp``, else
the dataset's). It runs in Lightning's
predict loop (``revlight.tasks.frames``): ``trainer=ddp trainer.devices=N`` split the frames
between processes, and the metrics are summed over them (equal to a one-process run's).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from revlight.data.io import DataError
from revlight.data.module import dataset_from_config
from revlight.tasks.common import load_model, output_dir, write_metrics
from revlight.tasks.folder_scoring import evaluate_folder, viz_scale
from revlight.tasks.claim import Made, made_of

log = logging.getLogger("revlight")


@made_of(Made(keys=("data", "backbone"), files=("ckpt", "predictions")))
def evaluate(cfg: Any) -> dict[str, dict[str, float]] | None:
    """The task: evaluate ``predictions`` (a folder) on ``data`` and write the metrics."""
    from revlight.metrics import metrics_table

    if cfg.get("predictions") is None and cfg.get("ckpt") is None:
        raise DataError(Path("."), "task=evaluate needs predictions=DIR (a folder of <id>.png) "
                                   "or ckpt=PATH (a stereo network to run first)")
    out = output_dir(cfg)
    dataset = dataset_from_config(cfg.data)
    predictions, model = cfg.get("predictions"), None
    if predictions is None:  # run the checkpoint's network first (resumable)
        model, predictions = load_model(cfg), out / "predictions"
    trainer, results = evaluate_folder(cfg, dataset, Path(predictions), out, model=model,
                                       save_viz=bool(cfg.task.save_viz),
                                       viz_max_disp=viz_scale(cfg, model),
                                       per_image=bool(cfg.task.per_image),
                                       max_depth=float(cfg.task.max_depth),
                                       protocol=str(cfg.task.get("protocol") or "network"),
                                       baseline=cfg.task.get("baseline"),
                                       overwrite=bool(cfg.task.get("overwrite")))
    if not trainer.is_global_zero:
        return None
    epe = (results.get("all") or {}).get("epe")
    if epe is None or epe != epe:  # NaN: not one pixel of ground truth was valid
        raise DataError(Path(str(cfg.data.root)), f"no frame of {dataset.name} "
                        f"{dataset.split} ({len(dataset)} frames) has a valid ground-truth "
                        "pixel: nothing to score (is it a split without ground truth?)")
    table = metrics_table(results)
    write_metrics(out, results, table)
    print(f"{dataset.name} {dataset.split}: {len(dataset)} frames, predictions "
          f"{predictions}\n\n{table}")
    log.info("wrote %s", out / "metrics.json")
    return results
