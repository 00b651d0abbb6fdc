"""Per-frame tasks in Lightning's predict loop: the frames split between processes.

``task=proxies``, ``task=predict``, ``task=evaluate`` and ``task=distill`` each turn one frame
into files (or metric updates). They run as a :class:`FrameModule` in ``trainer.predict``,
so ``trainer=ddp trainer.devices=N`` (and ``trainer.num_nodes=M``, under SLURM or torchrun)
give each process its own frames: :class:`RankFrames` hands every frame to exactly one
process, without the padding training uses, so each file is written once. A frame whose
files exist is skipped (the run resumes), and the metrics, updated by the process that owns
each frame, are summed across the processes when computed (torchmetrics), so they equal a
one-process run's.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import lightning as L
import torch
from omegaconf import OmegaConf
from torch.utils.data import DataLoader, Sampler

from revlight.tasks.trainers import build_trainer

log = logging.getLogger("revlight")


class FrameModule(L.LightningModule):
    """A LightningModule whose ``predict_step`` handles one frame (batch size 1).

    Subclasses implement ``predict_step`` and return a dict with at least ``"done"``
    (True when the frame was computed, False when its files were kept from an earlier run).
    Networks and metrics held as attributes move to the process's device with the module.
    A process may own no frame (fewer frames than processes).
    """

    def __init__(self) -> None:
        super().__init__()
        self.allow_zero_length_dataloader_with_multiple_devices = True

    def on_predict_batch_start(self, batch: Any, batch_idx: int, dataloader_idx: int = 0) -> None:
        """Before each frame: end here if a stop was asked for (SIGTERM; the frames done so
        far are whole on disk and kept by the next run)."""
        from revlight import stopping

        stopping.check(f"after {batch_idx} frame(s) of this process")


class RankFrames(Sampler[int]):
    """Frames ``rank, rank + world, ...`` of ``count``: each frame to exactly one process,
    none repeated, a process possibly with none. The rank is read when iterated, once the
    processes have started."""

    def __init__(self, count: int) -> None:
        self.count = count

    @staticmethod
    def _ranks() -> tuple[int, int]:
        if torch.distributed.is_available() and torch.distributed.is_initialized():
            return torch.distributed.get_rank(), torch.distributed.get_world_size()
        return 0, 1

    def __iter__(self) -> Iterator[int]:
        rank, world = self._ranks()
        return iter(range(rank, self.count, world))

    def __len__(self) -> int:
        rank, world = self._ranks()
        return len(range(rank, self.count, world))


def device_arguments(device: str | None) -> dict[str, Any]:
    """Trainer arguments for a task's ``device`` option: ``auto`` (or None) leaves the
    ``trainer`` config to decide; ``cpu``, ``cuda`` and ``cuda:N`` name the accelerator
    (and the GPU)."""
    name = str(device or "auto")
    if name == "auto":
        return {}
    if name == "cpu":
        return {"accelerator": "cpu"}
    if name == "cuda":
        return {"accelerator": "gpu"}
    if name.startswith("cuda:"):
        return {"accelerator": "gpu", "devices": [int(name.split(":", 1)[1])]}
    return {"accelerator": name}


def predict_frames(cfg: Any, module: FrameModule, frames: Any, out: Path, what: str,
                   num_workers: int = 0) -> tuple[Any, list[dict[str, Any]], tuple[int, int]]:
    """Run ``module`` over ``frames`` (a dataset or a list of samples) in Lightning's predict
    loop, with ``cfg.trainer``'s devices, processes and nodes.

    Returns:
        The Trainer (its ``global_rank``, ``world_size`` and ``strategy``), this process's
        results (one dict per frame it owned), and the numbers of frames computed and kept
        from an earlier run by all processes together. Every process has finished its frames
        when this returns.
    """
    device = OmegaConf.select(cfg, "task.device")
    # revlight's sampler, not Lightning's: its predict sampler cannot give a process no frame
    trainer = build_trainer(cfg, out, logger=False, max_epochs=1, use_distributed_sampler=False,
                            **device_arguments(device))
    loader = DataLoader(frames, batch_size=1, sampler=RankFrames(len(frames)),
                        num_workers=int(num_workers))
    results = trainer.predict(module, dataloaders=loader, return_predictions=True) or []
    done = sum(bool(r["done"]) for r in results)
    log.info("%s: %d frames computed, %d kept from an earlier run (process %d of %d)", what,
             done, len(results) - done, trainer.global_rank, trainer.world_size)
    # a collective call: it also waits for the other processes to finish their frames
    totals = trainer.strategy.reduce(torch.tensor([done, len(results) - done],
                                                  device=trainer.strategy.root_device),
                                     reduce_op="sum")
    return trainer, results, (int(totals[0]), int(totals[1]))
