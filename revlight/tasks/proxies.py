"""``task=proxies``: a proxy source over a dataset split, one 16-bit PNG per frame.

Writes ``output_dir/proxies/<id>.png`` (disparity x 256, 0 = no proxy) atomically; frames
whose file exists are kept (the run resumes) unless ``task.overwrite=true``. With
``task.right=true`` it also writes right-view proxies to ``output_dir/proxies_right/``, by
running the source on the mirrored and swapped pair. Where the dataset has ground truth,
the statistics of the paper's Table 1 (density, overlap, D1 and EPE on All and Noc) go to
``metrics.json`` / ``metrics.md`` and are printed. It runs in Lightning's predict loop
(``revlight.tasks.frames``): ``trainer=ddp trainer.devices=N`` split the frames between
processes; ``task.device`` picks the accelerator (``auto``: the ``trainer`` config's). With
``task.save_viz=true`` each frame's sheet goes to ``output_dir/viz/<id>.png``.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import torch
from torch import Tensor

from revlight.data import io
from revlight.data.module import dataset_from_config
from revlight.registry import build_from_config
from revlight.tasks.common import output_dir, write_metrics
from revlight.tasks.frames import FrameModule, predict_frames
from revlight.tasks.claim import Made, made_of

log = logging.getLogger("revlight")



def right_view(source: Any, batch: dict[str, Any]) -> Tensor:
    """Right-view proxies: the source on the mirrored, swapped pair, mirrored back."""
    swapped = {"left": batch["right"].flip(-1), "right": batch["left"].flip(-1),
               "meta": batch["meta"]}
    return source(swapped).flip(-1)


class ProxiesModule(FrameModule):
    """The predict step of ``task=proxies``: one frame -> its proxy files.

    Args:
        source: the proxy source (``source(batch) -> B x 1 x H x W``).
        out: the task's output folder.
        overwrite, right: see the module docstring.
        save_viz: also write the frame's sheet, ``viz/<id>.png`` (image, ground truth and the
            proxies' error where the frame has them, proxies, colour bar to ``viz_max_disp``).
    """

    def __init__(self, source: Any, out: Path, overwrite: bool = False, right: bool = False,
                 protocol: str = "proxy", save_viz: bool = False,
                 viz_max_disp: float = 192.0) -> None:
        super().__init__()
        from revlight.metrics import RegionMetrics

        self.source, self.overwrite, self.right = source, overwrite, right
        self.viz = out / "viz" if save_viz else None
        self.viz_max_disp = float(viz_max_disp)
        self.folders = {"proxy": out / "proxies"} | (
            {"proxy_right": out / "proxies_right"} if right else {})
        self.metrics = RegionMetrics(protocol=protocol)

    def predict_step(self, batch: dict[str, Any], batch_idx: int) -> dict[str, Any]:
        sample_id = batch["meta"]["id"][0]
        paths = {key: folder / f"{sample_id}.png" for key, folder in self.folders.items()}
        done = self.overwrite or not all(p.is_file() for p in paths.values())
        if done:
            # full precision whatever trainer.precision says: matching and filtering are
            # exact integer and float32 algorithms, not a network to run in half precision
            with torch.autocast(self.device.type, enabled=False):
                proxy = self.source(batch)
                proxy_right = right_view(self.source, batch) if self.right else None
            io.write_disparity(paths["proxy"], proxy[0, 0].float().cpu().numpy())
            if proxy_right is not None:
                io.write_disparity(paths["proxy_right"], proxy_right[0, 0].float().cpu().numpy())
        # measured as stored (1/256 px steps), so a resumed run reports the same figures
        proxy = torch.from_numpy(io.read_disparity(paths["proxy"]))[None, None]
        if "gt" in batch:
            self.metrics.update(proxy.to(batch["gt"].device), batch["gt"],
                                gt_noc=batch.get("gt_noc"))
        if self.viz is not None and (done or not (self.viz / f"{sample_id}.png").is_file()):
            from revlight.tasks.folder_scoring import save_frame_viz

            save_frame_viz(self.viz / f"{sample_id}.png", batch, proxy, self.viz_max_disp,
                           name="proxies")
        return {"id": sample_id, "done": done, "empty": not bool((proxy > 0).any())}


@made_of(Made(keys=("data", "proxy", "task.right")))
def proxies(cfg: Any) -> dict[str, dict[str, float]] | None:
    """The task: proxies of ``proxy`` (by default the ``matcher`` + ``filter``) over ``data``."""
    from revlight.metrics import TABLE1_COLUMNS, metrics_table, with_protocol

    out = output_dir(cfg)
    source = build_from_config("proxy", cfg.proxy)
    dataset = dataset_from_config(cfg.data)
    from revlight.tasks.folder_scoring import viz_scale

    module = ProxiesModule(source, out, bool(cfg.task.overwrite), bool(cfg.task.right),
                           str(cfg.task.get("protocol") or "proxy"),
                           bool(cfg.task.get("save_viz")), viz_scale(cfg))
    trainer, results, (done, kept) = predict_frames(cfg, module, dataset, out, "proxies",
                                                    int(cfg.task.num_workers))
    empty = [r["id"] for r in results if r["empty"]]
    if empty:
        log.warning("%d frame(s) have no proxy at all (they will give no training signal): %s",
                    len(empty), ", ".join(empty[:10]) + (" ..." if len(empty) > 10 else ""))
    # every process computes (a collective call): the sums of all processes' frames
    has_gt = len(dataset) > 0 and "gt" in dataset[0]
    metrics = with_protocol(module.metrics.compute(), module.metrics.protocol) if has_gt else None
    if not trainer.is_global_zero:
        return None
    print(f"proxies of {dataset.name} {dataset.split} ({len(dataset)} frames: {done} written, "
          f"{kept} kept) in {out / 'proxies'}")
    if metrics is not None:
        table = metrics_table(metrics, columns=TABLE1_COLUMNS)
        write_metrics(out, metrics, table)
        print(f"\n{table}")
    return metrics
