"""``task=distill``: consensus proxies from a trained completion network.

Reads ``data``, ``ckpt=PATH`` (a ``task=train_mcn`` checkpoint), ``proxies=DIR`` (the sparse
D' the network completes) and the ``consensus`` settings; writes
``output_dir/consensus/<id>.png`` (16-bit, disparity x 256, 0 = rejected) and, with
``task.save_variance``, ``output_dir/variance/<id>.png`` (the variance of the inferences in
px^2, x 256, clipped at 255.99). With ``task.right`` it also writes the right view's,
``consensus_right/`` and ``variance_right/``: the same consensus on the right image with the
right-view proxies ``task.proxies_right`` (as the authors' code distills the right view,
for the stereo networks' flip-and-swap; ``task.right_mirror`` mirrors both first and the
result back, so the network sees a left-like view). Frames whose files exist are kept
(resumable) unless ``task.overwrite``. With ``task.save_viz`` it also writes a sheet per frame
and view, ``viz/<id>.png`` (``viz_right/``): the image, the consensus (0 .. the dataset's
``max_disp`` px) and the variance of the inferences (0 .. 4 gamma px^2, gamma marked). It runs in Lightning's predict loop, so ``trainer.devices=N`` (or
several nodes) split the frames between processes. Where the dataset has ground truth, the
statistics of the paper's Table 1 go to ``metrics.json`` / ``metrics.md`` and are printed.
"""

from __future__ import annotations

import logging
import zlib
from pathlib import Path
from typing import Any

import torch

from revlight.data import io
from revlight.data.module import dataset_from_config
from revlight.registry import build_from_config
from revlight.tasks.common import output_dir, require_proxies, write_metrics
from revlight.tasks.frames import FrameModule, predict_frames
from revlight.tasks.folder_scoring import score_folder, viz_scale
from revlight.tasks.claim import Made, made_of

log = logging.getLogger("revlight")

#: Largest variance a 16-bit PNG (x 256) holds.
VARIANCE_MAX = 65535 / 256


class DistillModule(FrameModule):
    """The predict step of ``task=distill``: one frame -> its consensus files.

    Args:
        net: the completion network.
        consensus: a consensus (``consensus(model, image, proxy) -> (proxy, variance)``).
        out: the task's output folder.
        save_variance, overwrite: see the module docstring.
        seed: seed of the random draws, combined with the frame's id so that a frame's
            result does not depend on which process or run computes it.
        right, right_mirror: see the module docstring.
        channels_last: on the CPU, hold the network's weights channels-last, so its
            convolutions run in that layout (faster there, ``benchmarks/consensus.py``; the
            maps differ from the default layout's by float rounding, ~1e-6 px).
        viz: None, or ``(max_disp, gamma)``: write each view's sheet (``viz/<id>.png``) on that
            disparity scale with gamma marked on the variance's.
    """

    def __init__(self, net: torch.nn.Module, consensus: Any, out: Path, save_variance: bool = True,
                 overwrite: bool = False, seed: int = 0, right: bool = False,
                 right_mirror: bool = False, channels_last: bool = False,
                 viz: tuple[float, float] | None = None) -> None:
        super().__init__()
        self.viz = viz
        self.net, self.consensus = net.eval(), consensus
        self.out, self.save_variance, self.overwrite, self.seed = out, save_variance, overwrite, seed
        self.right, self.right_mirror, self.channels_last = right, right_mirror, channels_last

    def on_predict_start(self) -> None:
        if self.channels_last and self.device.type == "cpu":
            self.net.to(memory_format=torch.channels_last)

    def paths(self, sample_id: str) -> dict[str, Path]:
        paths = {}
        for suffix in ("", "_right") if self.right else ("",):
            paths["consensus" + suffix] = self.out / f"consensus{suffix}" / f"{sample_id}.png"
            if self.save_variance:
                paths["variance" + suffix] = self.out / f"variance{suffix}" / f"{sample_id}.png"
            if self.viz is not None:
                paths["viz" + suffix] = self.out / f"viz{suffix}" / f"{sample_id}.png"
        return paths

    def _views(self, batch: dict[str, Any], sample_id: str):
        """(suffix, image, proxy, mirrored) of each view to distill."""
        yield "", batch["left"], batch["proxy"], False
        if self.right:
            if "proxy_right" not in batch:
                raise io.DataError(self.out, f"frame '{sample_id}' has no right-view proxy "
                                             "(task.proxies_right)")
            yield "_right", batch["right"], batch["proxy_right"], self.right_mirror

    def predict_step(self, batch: dict[str, Any], batch_idx: int) -> dict[str, Any]:
        sample_id = batch["meta"]["id"][0]
        paths = self.paths(sample_id)
        if not self.overwrite and all(p.is_file() for p in paths.values()):
            return {"id": sample_id, "done": False}
        if "proxy" not in batch:
            raise io.DataError(self.out, f"frame '{sample_id}' has no proxy to complete")
        for suffix, image, points, mirrored in self._views(batch, sample_id):
            generator = torch.Generator(device=image.device)
            generator.manual_seed(zlib.crc32(f"{self.seed}:{sample_id}{suffix}".encode()))
            if mirrored:
                image, points = image.flip(-1), points.flip(-1)
            proxy, variance = self.consensus(self.net, image, points, generator)
            if mirrored:
                proxy, variance = proxy.flip(-1), variance.flip(-1)
            io.write_disparity(paths["consensus" + suffix], proxy[0, 0].cpu().numpy())
            if self.save_variance:
                io.write_disparity(paths["variance" + suffix],
                                   variance[0, 0].clamp(0, VARIANCE_MAX).cpu().numpy())
            if self.viz is not None:
                from revlight.viz import variance_sheet

                shown = image.flip(-1) if mirrored else image  # as the view is, unmirrored
                io.write_image(paths["viz" + suffix], variance_sheet(
                    shown[0].permute(1, 2, 0).float().cpu().numpy(), proxy[0, 0].cpu().numpy(),
                    variance[0, 0].float().cpu().numpy(), *self.viz))
        return {"id": sample_id, "done": True}


@made_of(Made(keys=("data", "consensus", "seed", "task.right", "task.right_mirror",
                   "task.save_variance"),
              files=("ckpt", "proxies", "task.proxies_right")))
def distill(cfg: Any) -> dict[str, dict[str, float]] | None:
    """The task: consensus proxies of every frame of ``data``."""
    from revlight.completion.module import load_completion
    from revlight.metrics import TABLE1_COLUMNS, metrics_table

    out = output_dir(cfg)
    proxies = require_proxies(cfg, "distill")
    if cfg.get("ckpt") is None:
        raise io.DataError(Path("."), "task=distill needs ckpt=PATH (a train_mcn checkpoint)")
    if cfg.get("consensus") is None:
        raise ValueError("task=distill needs consensus settings (consensus=arc, rc, ac, r, plain)")
    net = load_completion(cfg.ckpt)
    consensus = build_from_config("consensus", cfg.consensus)
    right = bool(cfg.task.right)
    labels = {"proxies": str(proxies)}
    if right:
        folder = cfg.task.get("proxies_right")
        if folder is None or not Path(folder).is_dir():
            raise io.DataError(Path(str(folder)), "task.right=true distills the right view and "
                               "needs its proxies: task.proxies_right=DIR (task=proxies "
                               "task.right=true writes proxies_right/)")
        labels["proxies_right"] = str(folder)
    dataset = dataset_from_config(cfg.data, **labels)
    module = DistillModule(net, consensus, out, bool(cfg.task.save_variance),
                           bool(cfg.task.overwrite), int(cfg.seed), right,
                           bool(cfg.task.right_mirror),
                           bool(cfg.task.channels_last),
                           viz=(viz_scale(cfg), float(cfg.consensus.get("gamma") or float("inf")))
                           if cfg.task.save_viz else None)
    trainer, _, _ = predict_frames(cfg, module, dataset, out, "distill", int(cfg.task.num_workers))
    if not trainer.is_global_zero:
        return None
    print(f"consensus proxies of {dataset.name} {dataset.split} ({len(dataset)} frames) in "
          f"{out / 'consensus'}")
    if len(dataset) and "gt" in dataset[0]:
        metrics = score_folder(dataset, out / "consensus", str(cfg.task.get("protocol") or "proxy"))
        table = metrics_table(metrics, columns=TABLE1_COLUMNS)
        write_metrics(out, metrics, table)
        print(f"\n{table}")
        return metrics
    return None
