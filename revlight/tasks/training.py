"""What the training and prediction tasks share: the Trainer, checkpoints, resuming."""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

log = logging.getLogger("revlight")

#: Where a training task keeps its checkpoints, under its output_dir.
CHECKPOINTS = "checkpoints"


def _stderr_bar() -> Any:
    from lightning.pytorch.callbacks import TQDMProgressBar

    class StderrProgressBar(TQDMProgressBar):
        """Lightning's progress bar (rate, ETA) on stderr: stdout holds what a task prints."""

        @staticmethod
        def _on_stderr(make: Any) -> Any:
            # Lightning's bars take ``file=sys.stdout`` when made; point it at stderr then.
            stdout, sys.stdout = sys.stdout, sys.stderr
            try:
                return make()
            finally:
                sys.stdout = stdout

        def init_sanity_tqdm(self):
            return self._on_stderr(super().init_sanity_tqdm)

        def init_train_tqdm(self):
            return self._on_stderr(super().init_train_tqdm)

        def init_validation_tqdm(self):
            return self._on_stderr(super().init_validation_tqdm)

        def init_predict_tqdm(self):
            return self._on_stderr(super().init_predict_tqdm)

        def init_test_tqdm(self):
            return self._on_stderr(super().init_test_tqdm)

    return StderrProgressBar(refresh_rate=1)


def trainer_arguments(cfg: Any) -> dict[str, Any]:
    """The ``trainer`` config as Trainer keyword arguments."""
    node = cfg.get("trainer") or {}
    return dict(OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else node)


def build_trainer(cfg: Any, out: Path, checkpoint_every: int | None = None,
                  logger: bool = True, **overrides: Any) -> Any:
    """A Lightning Trainer from ``cfg.trainer``, writing under ``out``.

    Args:
        cfg: the composed config (``trainer``, ``logger``).
        out: the task's output folder; checkpoints go to ``out/checkpoints`` (``last.ckpt``,
            written every ``checkpoint_every`` steps and at the end of every epoch).
        checkpoint_every: steps between checkpoints (None: none, e.g. for prediction).
        logger: use the ``logger`` config (False: no logger).
        overrides: Trainer arguments that win over the config.
    """
    import lightning as L
    from lightning.pytorch.callbacks import ModelCheckpoint

    from revlight.loggers import build_logger

    params = trainer_arguments(cfg) | overrides
    callbacks = [_stderr_bar()]
    if checkpoint_every is not None:
        callbacks.append(ModelCheckpoint(dirpath=out / CHECKPOINTS, save_last=True, save_top_k=0,
                                         every_n_train_steps=int(checkpoint_every)))
    params.setdefault("enable_checkpointing", checkpoint_every is not None)
    params.setdefault("enable_model_summary", False)
    return L.Trainer(default_root_dir=str(out), callbacks=callbacks,
                     logger=build_logger(cfg.get("logger"), str(out)) if logger else False,
                     **params)


def resume_checkpoint(out: Path, resume: bool = True) -> str | None:
    """``out/checkpoints/last.ckpt`` when it exists and ``resume`` is on, else None."""
    last = out / CHECKPOINTS / "last.ckpt"
    if resume and last.is_file():
        log.info("resuming from %s", last)
        return str(last)
    return None


def finish_training(trainer: Any, out: Path, what: str) -> dict[str, Any]:
    """Save ``out/checkpoints/last.ckpt`` at the final step, print ``what`` with the
    validation metrics, and return the run's summary (checkpoint, steps, logged metrics)."""
    last = out / CHECKPOINTS / "last.ckpt"
    # The periodic saves may stop short of the last step (max_steps inside an epoch); every
    # rank calls this, Lightning writes it once.
    trainer.save_checkpoint(last)
    metrics = {k: float(v) for k, v in trainer.callback_metrics.items()}
    if trainer.is_global_zero:  # under DDP every process gets here; one tells
        print(f"{what} for {trainer.global_step} steps ({trainer.world_size} process"
              f"{'es' if trainer.world_size > 1 else ''}); checkpoint {last}")
    shown = {k: v for k, v in metrics.items() if k.startswith("val/")}
    if shown and trainer.is_global_zero:
        print("\n".join(f"  {k}: {v:.3f}" for k, v in sorted(shown.items())))
    return {"checkpoint": str(last), "steps": int(trainer.global_step), **metrics}


def log_validation(module: Any, metrics: Any, keys: tuple[str, ...]) -> None:
    """Log ``val/<region>_<key>`` from a :class:`revlight.metrics.RegionMetrics` and reset it;
    nothing when it saw no frame."""
    try:
        results = metrics.compute()
    except (ValueError, RuntimeError):  # nothing was validated
        return
    finally:
        metrics.reset()
    for region, values in results.items():
        for key in keys:
            if key in values:
                module.log(f"val/{region}_{key}", float(values[key]))
