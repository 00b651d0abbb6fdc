"""Training callbacks chosen by the ``callbacks`` config group, and the sample-sheet callback.

Every training keeps ``checkpoints/last.ckpt`` (every ``task.checkpoint_every`` steps and at
the end; resuming reads it). The ``callbacks`` config adds Lightning's callbacks:

- ``best``: ``checkpoints/best.ckpt``, the checkpoint with the best ``monitor`` value, where
  the training validates (a validation split with ground truth);
- ``lr_monitor``: the learning rate logged every step (with a logger);
- ``progress_bar``: the progress bar (rate, ETA) on stderr;
- ``early_stopping``: ``{patience, min_delta}`` stops the training when ``monitor`` has not
  improved for ``patience`` validations (where it validates);
- ``extra``: more callbacks, ``name: {_target_: a.Class, **arguments}``, built by Hydra's
  ``instantiate`` (``+callbacks.extra.swa={_target_: lightning.pytorch.callbacks.
  StochasticWeightAveraging, swa_lrs: 1e-5}``).

``monitor`` (null: the training's own, ``val/all_d1``) and ``mode`` (``min``) say which
validation metric counts and which way is better.
"""

from __future__ import annotations

import logging
import math
import sys
from pathlib import Path
from typing import Any

from lightning.pytorch.callbacks import Callback, ModelCheckpoint

from revlight.checkpoints import CHECKPOINTS

log = logging.getLogger("revlight")

#: The metric the best checkpoint and early stopping follow unless told: every training
#: module logs it where it validates.
DEFAULT_MONITOR = "val/all_d1"


class SampleSheets(Callback):
    """Every ``every`` steps, a picture of the training batch's first sample to the logger.

    The module draws it: ``pl_module.sample_sheet(batch)`` returns an H x W x 3 uint8 sheet
    (image, proxy, prediction, error); loggers that take no images are skipped.
    """

    def __init__(self, every: int) -> None:
        self.every = int(every)

    def on_train_batch_end(self, trainer: Any, pl_module: Any, outputs: Any, batch: Any,
                           batch_idx: int) -> None:
        from revlight.loggers import log_image, takes_images

        step = trainer.global_step
        if self.every <= 0 or step % self.every or not trainer.is_global_zero:
            return
        targets = [lg for lg in trainer.loggers if takes_images(lg)]
        if not targets or not hasattr(pl_module, "sample_sheet"):
            return
        sheet = pl_module.sample_sheet(batch)
        for logger in targets:
            log_image(logger, "train/sample", sheet, step)


class BestCheckpoint(ModelCheckpoint):
    """``ModelCheckpoint`` keeping the best ``monitor`` value, quiet where a validation logged
    no such metric (a validation split without ground truth) instead of failing the run."""

    def on_validation_end(self, trainer: Any, pl_module: Any) -> None:
        if self.monitor in trainer.callback_metrics:
            super().on_validation_end(trainer, pl_module)


def stderr_progress_bar() -> Any:
    """Lightning's progress bar, drawn on stderr."""
    from lightning.pytorch.callbacks import TQDMProgressBar

    class StderrProgressBar(TQDMProgressBar):
        """Lightning's progress bar (rate, ETA) on stderr: stdout holds what a task prints.

        The training bar counts the run's optimizer steps, not one epoch's batches: its total
        is ``trainer.max_steps`` or ``max_epochs`` x the steps of an epoch, whichever ends
        the run first, so its rate and time left are the run's (a resumed run starts at its
        step, and its rate counts only the steps of this run). Where neither is known, it is
        Lightning's per-epoch bar.
        """

        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            self._run_bar_started = False

        @staticmethod
        def run_total(trainer: Any) -> int | None:
            """The optimizer steps the run ends at, when known."""
            limits = []
            if trainer.max_steps is not None and trainer.max_steps > 0:
                limits.append(int(trainer.max_steps))
            batches = trainer.num_training_batches
            epochs = trainer.max_epochs
            if epochs is not None and epochs > 0 and math.isfinite(batches) and batches > 0:
                per_epoch = math.ceil(batches / max(1, trainer.accumulate_grad_batches))
                limits.append(int(epochs) * per_epoch)
            return min(limits) if limits else None

        def on_train_start(self, trainer: Any, *args: Any) -> None:
            super().on_train_start(trainer, *args)
            self._run_bar_started = False

        def on_train_epoch_start(self, trainer: Any, *args: Any) -> None:
            total = self.run_total(trainer)
            if total is None or self._leave:
                super().on_train_epoch_start(trainer, *args)
                return
            bar = self.train_progress_bar
            if not self._run_bar_started:
                bar.reset(total=total)
                bar.initial = bar.n = min(trainer.global_step, total)
                self._run_bar_started = True
            bar.set_description(f"Epoch {trainer.current_epoch}")

        def on_train_batch_end(self, trainer: Any, pl_module: Any, outputs: Any, batch: Any,
                               batch_idx: int) -> None:
            if not self._run_bar_started:
                super().on_train_batch_end(trainer, pl_module, outputs, batch, batch_idx)
                return
            bar, step = self.train_progress_bar, trainer.global_step
            if bar is not None and self._should_update(step, bar.total) and not bar.disable:
                bar.n = step
                bar.refresh()
                bar.set_postfix(self.get_metrics(trainer, pl_module))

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


def build_callbacks(cfg: Any, out: Path, checkpoint_every: int | None, validates: bool,
                    has_logger: bool, viz_every: int = 0) -> list[Any]:
    """The Trainer's callbacks from the ``callbacks`` config.

    Args:
        cfg: the ``callbacks`` config (None: progress bar and last checkpoint only).
        out: the task's output folder (checkpoints under ``out/checkpoints``).
        checkpoint_every: steps between ``last.ckpt`` saves (None: no checkpoint at all).
        validates: whether the training validates (the best checkpoint and early stopping
            need it).
        has_logger: whether the Trainer has a logger (the learning-rate monitor needs one).
        viz_every: steps between sample sheets (0: none).
    """
    from lightning.pytorch.callbacks import EarlyStopping, LearningRateMonitor
    from omegaconf import DictConfig, OmegaConf

    if isinstance(cfg, DictConfig):
        cfg = OmegaConf.to_container(cfg, resolve=True)
    cfg = dict(cfg or {"best": False, "lr_monitor": False, "progress_bar": True})
    monitor = cfg.get("monitor") or DEFAULT_MONITOR
    mode = cfg.get("mode", "min")
    callbacks: list[Any] = [stderr_progress_bar()] if cfg.get("progress_bar", True) else []
    if checkpoint_every is not None:
        # No version counter: a run resumed from a periodic save (whose callback state does
        # not know the file yet) must overwrite last.ckpt, not start a last-v1.ckpt beside it.
        callbacks.append(ModelCheckpoint(dirpath=out / CHECKPOINTS, save_last=True, save_top_k=0,
                                         every_n_train_steps=int(checkpoint_every),
                                         enable_version_counter=False))
        if cfg.get("best") and validates:
            callbacks.append(BestCheckpoint(dirpath=out / CHECKPOINTS, filename="best",
                                              monitor=monitor, mode=mode, save_top_k=1,
                                              auto_insert_metric_name=False,
                                              enable_version_counter=False,
                                              save_on_train_epoch_end=False))
    if cfg.get("lr_monitor") and has_logger:
        callbacks.append(LearningRateMonitor(logging_interval="step"))
    stopping = cfg.get("early_stopping")
    if stopping:
        if validates:
            callbacks.append(EarlyStopping(monitor=monitor, mode=mode, strict=False,
                                           check_on_train_epoch_end=False, **dict(stopping)))
        else:
            log.warning("callbacks.early_stopping is set but this training does not validate "
                        "(no validation split with ground truth): it will not stop early")
    if viz_every and has_logger:
        callbacks.append(SampleSheets(viz_every))
    for name, spec in (cfg.get("extra") or {}).items():
        callbacks.append(callback_from_spec(spec, f"callbacks.extra.{name}"))
    return callbacks


def callback_from_spec(spec: Any, where: str, hint: str = "") -> Any:
    """The Lightning callback a ``{_target_: a.Class, **arguments}`` spec names, built by
    Hydra's ``instantiate``.

    The target is checked before anything is called: it must be a ``Callback`` class. Its
    arguments are passed as they are written (``_recursive_=False``: a nested ``_target_``
    is a plain value, never called), so a config can only construct a callback.

    Raises:
        ValueError: the spec has no ``_target_``, or names something that is not a Callback
            class (the message names ``where`` the spec was given, and ``hint``).
    """
    from hydra.errors import HydraException
    from hydra.utils import get_object, instantiate

    if not isinstance(spec, dict) or "_target_" not in spec:
        raise ValueError(f"{where} needs a _target_ (a callback class), got {spec!r}{hint}")
    target = spec["_target_"]
    try:
        cls = get_object(target) if isinstance(target, str) else target
    except (HydraException, ImportError, ValueError) as error:
        raise ValueError(f"{where}: {target} is not a class that can be imported ({error})"
                         f"{hint}") from None
    if not (isinstance(cls, type) and issubclass(cls, Callback)):
        raise ValueError(f"{where}: {target} is not a Lightning Callback class{hint}")
    return instantiate(spec, _convert_="all", _recursive_=False)
