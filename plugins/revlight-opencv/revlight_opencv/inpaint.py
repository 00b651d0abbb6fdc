"""A pipeline stage of this plugin: proxies densified by OpenCV's inpainting.

``inpaint`` (a ``stage``) runs ``task=inpaint_proxies`` on the proxies stage's output: every
pixel without a proxy gets a value propagated from the proxies around it by
``cv2.inpaint`` (Navier-Stokes by default; Telea's fast marching misses a slanted plane by
0.9 px on average where Navier-Stokes misses it by 0.04 px, the plugin's test), the proxies
themselves are kept as they are. Its labels are the supervision ``inpainted``: with
``task.stages=[proxies,inpaint,train_stereo,evaluate] task.supervision=inpainted`` the
stereo network learns from them, flip-and-swap included (``proxies_right/``). A baseline of
the kind the paper's consensus answers: dense labels from sparse proxies with no network.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from revlight.pipeline import Input, Labels, Output, Setting, Stage

log = logging.getLogger("revlight")

METHODS = {"ns": cv2.INPAINT_NS, "telea": cv2.INPAINT_TELEA}


def inpaint(proxy: np.ndarray, radius: float = 5.0, method: str = "ns") -> np.ndarray:
    """``proxy`` (H x W float, 0 = none) with every pixel without a proxy filled by
    ``cv2.inpaint`` from the proxies around it; a map without any proxy is returned as it is.

    Raises:
        ValueError: an unknown ``method`` or a radius below 1.
    """
    if method not in METHODS:
        raise ValueError(f"inpaint method '{method}': use one of {', '.join(METHODS)}")
    if radius < 1:
        raise ValueError(f"inpaint radius {radius}: at least 1 px")
    proxy = np.asarray(proxy, dtype=np.float32)
    holes = (proxy <= 0).astype(np.uint8)
    if not holes.any() or holes.all():
        return proxy.copy()
    filled = cv2.inpaint(proxy, holes, float(radius), METHODS[method])
    return np.where(holes > 0, np.maximum(filled, 0.0), proxy).astype(np.float32)


def inpaint_proxies(cfg: Any) -> dict[str, Any] | None:
    """The task: ``proxies=DIR`` (and ``task.proxies_right`` with ``task.right=true``)
    inpainted into ``output_dir/proxies/`` (``proxies_right/``), one 16-bit PNG per frame of
    ``data``, written atomically; frames already written are kept (the run resumes). Scored
    against the ground truth where the data has it (the proxy protocol: density, D1, EPE)."""
    from revlight.data import io
    from revlight.data.module import dataset_from_config
    from revlight.metrics import TABLE1_COLUMNS, metrics_table, with_protocol
    from revlight.tasks.common import output_dir, progress, require_proxies, write_metrics
    from revlight.tasks.folder_scoring import score_folder

    out = output_dir(cfg)
    sources = {"proxies": require_proxies(cfg, "inpaint_proxies")}
    if cfg.task.right:
        if not cfg.task.get("proxies_right"):
            raise io.DataError(Path("."), "task=inpaint_proxies task.right=true needs "
                                          "task.proxies_right=DIR (the right-view proxies)")
        sources["proxies_right"] = Path(cfg.task.proxies_right)
    dataset = dataset_from_config(cfg.data)
    ids = dataset.ids
    written = 0
    for sample_id in progress(ids, len(ids), "inpaint"):
        for name, source in sources.items():
            target = out / name / f"{sample_id}.png"
            if target.is_file() and not cfg.task.overwrite:
                continue
            proxy = io.read_disparity(source / f"{sample_id}.png")
            io.write_disparity(target, inpaint(proxy, float(cfg.task.radius), str(cfg.task.method)))
            written += 1
    print(f"inpainted proxies of {len(ids)} frames ({written} files written) in {out / 'proxies'}")
    if not len(dataset) or "gt" not in dataset[0]:
        return None
    metrics = with_protocol(score_folder(dataset, out / "proxies", protocol="proxy"), "proxy")
    table = metrics_table(metrics, columns=TABLE1_COLUMNS)
    write_metrics(out, metrics, table)
    print(f"\n{table}")
    return metrics


#: The stage: after the proxies (order 10) and before the stereo training (40).
STAGE = Stage(
    task="inpaint_proxies",
    order=35,
    reads=("data", "seed"),
    inputs=(Input("proxies", "proxies", "proxies"),
            Input("task.proxies_right", "proxies", "proxies_right",
                  when=Setting("task.right", True))),
    outputs=(Output("proxies"), Output("proxies_right", switch="task.right"),
             Output("metrics.json")),
    train_frames=True,
    scored="inpainted proxies (training split)",
    labels=Labels("inpainted", "proxies", "proxies_right"),
)
