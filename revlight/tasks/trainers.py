"""The Trainers of every task: what the training and prediction tasks share (the Trainer,
checkpoints, resuming, initial weights, the end of a training)."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from revlight.checkpoints import CHECKPOINTS, read_checkpoint, safe_checkpoint_io

log = logging.getLogger("revlight")


def trainer_arguments(cfg: Any) -> dict[str, Any]:
    """The ``trainer`` config as Trainer keyword arguments; a null one is left out (Lightning's
    default: ``conf/trainer/default.yaml`` lists every keyword, most of them null)."""
    node = cfg.get("trainer") or {}
    params = OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else node
    return {k: v for k, v in dict(params).items() if v is not None}


class _DropTips(logging.Filter):
    """Drops Lightning's advertisements (the cloud-logging tip)."""

    def filter(self, record: logging.LogRecord) -> bool:
        text = str(record.msg)
        return not (text.startswith("\N{ELECTRIC LIGHT BULB} Tip:") or "litlogger" in text)


def quiet_lightning() -> None:
    """Lightning's log lines once each, through the app's handlers, without its tips.

    Where the app's logging is set up (the root logger has handlers: Hydra's console and the
    run's ``revlight.log``), Lightning's own stream handlers are removed and its loggers
    propagate to the root, so each line is printed once, in the app's format, and lands in
    the log file too; its cloud-logging tip and a deprecation warning of its own internals
    (``LeafSpec``, raised by torch >= 2.10) are dropped. Elsewhere its loggers are left alone.
    """
    import warnings

    warnings.filterwarnings("ignore", message=r"`isinstance\(treespec, LeafSpec\)` is deprecated")
    for name in ("lightning.pytorch.utilities.rank_zero", "lightning.fabric.utilities.rank_zero"):
        source = logging.getLogger(name)
        if not any(isinstance(f, _DropTips) for f in source.filters):
            source.addFilter(_DropTips())
    if not logging.getLogger().handlers:
        return
    for name in ("lightning", "lightning.pytorch", "lightning.fabric"):
        logger = logging.getLogger(name)
        for handler in [h for h in logger.handlers if type(h) is logging.StreamHandler]:
            logger.removeHandler(handler)
        logger.propagate = True


def check_accelerator(accelerator: str) -> None:
    """Fail in one line where ``trainer.accelerator`` names a device this machine lacks.

    Raises:
        ValueError: ``gpu``/``cuda`` without CUDA, ``mps`` without MPS, saying what to type.
    """
    import torch

    name = accelerator.lower()
    if name in ("gpu", "cuda") and not torch.cuda.is_available():
        build = (f"torch {torch.__version__} is a CPU-only build" if torch.version.cuda is None
                 else f"torch {torch.__version__} (CUDA {torch.version.cuda}) finds no device")
        raise ValueError(f"trainer.accelerator={accelerator} needs a CUDA GPU, and {build}: use "
                         "trainer=cpu (or trainer.accelerator=auto)")
    if name == "mps" and not (hasattr(torch.backends, "mps") and torch.backends.mps.is_available()):
        raise ValueError(f"trainer.accelerator={accelerator} needs Apple's MPS, which this "
                         "machine lacks: use trainer=cpu (or trainer.accelerator=auto)")


def build_trainer(cfg: Any, out: Path, checkpoint_every: int | None = None,
                  logger: bool = True, validates: bool = False, **overrides: Any) -> Any:
    """A Lightning Trainer from ``cfg.trainer``, writing under ``out``.

    Args:
        cfg: the composed config (``trainer``, ``logger``, ``callbacks``, ``task.viz_every``).
        out: the task's output folder; checkpoints go to ``out/checkpoints`` (``last.ckpt``,
            written every ``checkpoint_every`` steps and at the end of every epoch, and
            ``best.ckpt`` with ``callbacks.best`` where the training validates).
        checkpoint_every: steps between checkpoints (None: none, e.g. for prediction).
        logger: use the ``logger`` config (False: no logger).
        validates: whether the training validates on ground truth (the best checkpoint and
            early stopping follow a validation metric).
        overrides: Trainer arguments that win over the config.

    Raises:
        ValueError: a ``trainer.callbacks`` entry that is not a ``{_target_: ...}`` callback.
    """
    import lightning as L

    from revlight.callbacks import build_callbacks, callback_from_spec
    from revlight.loggers import build_logger

    quiet_lightning()
    params = trainer_arguments(cfg) | overrides
    check_accelerator(str(params.get("accelerator", "auto")))
    extra = params.pop("callbacks", None) or []  # trainer.callbacks=[{_target_: ...}]
    built = build_logger(cfg.get("logger"), str(out)) if logger else False
    task = cfg.get("task") or {}
    callbacks = build_callbacks(cfg.get("callbacks") if checkpoint_every is not None else None,
                                out, checkpoint_every, validates, has_logger=bool(built),
                                viz_every=int(task.get("viz_every") or 0))
    for i, spec in enumerate(extra):
        callbacks.append(callback_from_spec(spec, f"trainer.callbacks[{i}]",
                                            "; or use +callbacks.extra.NAME={_target_: ...}"))
    from revlight import stopping

    callbacks.append(stopping.step_end_check())  # SIGTERM / SIGINT: end at the step's end
    params.setdefault("enable_checkpointing", checkpoint_every is not None)
    params.setdefault("enable_model_summary", False)
    from lightning.pytorch.plugins.io import CheckpointIO

    plugins = list(params.pop("plugins", None) or [])
    if not any(isinstance(p, CheckpointIO) for p in plugins):
        plugins.append(safe_checkpoint_io())
    return L.Trainer(default_root_dir=str(out), callbacks=callbacks, logger=built,
                     plugins=plugins, **params)


def _writer_alive(name: str) -> bool:
    """Whether the writer of a temporary file (``.<name>.<pid>.<random>.tmp``, see
    :func:`revlight.data.io.atomic_write_bytes`) still runs on this machine."""
    import os

    parts = name.split(".")
    pid = next((int(p) for p in reversed(parts[:-2]) if p.isdigit()), None)
    if pid is None or pid == os.getpid():
        return False  # no pid (an older revlight's), or this process's own: none in flight
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # another user's live process
    return True


def remove_stale_temporaries(out: Path) -> None:
    """Remove the temporary files a killed checkpoint save left in ``out/checkpoints``
    (a kill between write and rename cannot clean them up itself); a file whose writer still
    runs is left to it."""
    for stale in (out / CHECKPOINTS).glob(".*.tmp"):
        if _writer_alive(stale.name):
            log.info("leaving %s: its writer still runs", stale)
            continue
        log.info("removing %s, left by an interrupted checkpoint save", stale)
        stale.unlink(missing_ok=True)


def resume_checkpoint(out: Path, resume: bool = True, ckpt_path: str | None = None,
                      module: Any = None) -> str | None:
    """The checkpoint a training resumes from, or None for a fresh start.

    ``out/checkpoints/last.ckpt`` when it exists and ``resume`` is on (so a rerun of a
    training started from ``ckpt_path`` goes on from its own progress); else ``ckpt_path``
    (any checkpoint: a training resumed from another run's state, checked to fit ``module``
    where it is given); else None.

    Raises:
        DataError: ``ckpt_path`` is given but is not a file, or its weights do not fit
            ``module`` (another network's training).
    """
    remove_stale_temporaries(out)
    last = out / CHECKPOINTS / "last.ckpt"
    if resume and last.is_file():
        log.info("resuming from %s", last)
        return str(last)
    if ckpt_path is not None:
        from revlight.data.io import DataError

        if not Path(ckpt_path).is_file():
            raise DataError(Path(ckpt_path), "no such checkpoint file (ckpt_path= resumes a "
                                             "training from it)")
        if module is not None:
            check_fits(Path(ckpt_path), module)
        log.info("resuming from %s", ckpt_path)
        return str(ckpt_path)
    return None


def check_fits(path: Path, module: Any) -> None:
    """Stop where the checkpoint at ``path`` holds weights of another network than
    ``module``'s (names or shapes), before Lightning fails deep inside its loading.

    Raises:
        DataError: naming the file, how many weights differ and one of them.
    """
    from revlight.data.io import DataError

    state = (read_checkpoint(path) or {}).get("state_dict")
    if not isinstance(state, dict):
        raise DataError(path, "holds no state_dict: not a training checkpoint (ckpt_path= "
                              "resumes a training; init_ckpt= starts from released weights)")
    mine = module.state_dict()
    missing = [k for k in mine if k not in state]
    unexpected = [k for k in state if k not in mine]
    reshaped = [k for k in mine if k in state and tuple(state[k].shape) != tuple(mine[k].shape)]
    if missing or unexpected or reshaped:
        example = (f"{reshaped[0]} is {tuple(state[reshaped[0]].shape)} there, "
                   f"{tuple(mine[reshaped[0]].shape)} here" if reshaped else
                   f"{(missing or unexpected)[0]} is {'missing there' if missing else 'extra'}")
        raise DataError(path, f"is the training of another network: {len(missing)} weights "
                              f"missing, {len(unexpected)} extra, {len(reshaped)} of another "
                              f"shape ({example}); ckpt_path= resumes the same network's "
                              "training, init_ckpt= starts from weights")


def load_initial_weights(model: Any, path: str | None, kind: str, name: str,
                         prefix: str) -> None:
    """Fine-tuning: ``model``'s weights from the checkpoint at ``path`` (``init_ckpt=``).

    Takes a revlight training checkpoint (the tensors under ``prefix``, e.g. ``backbone.``),
    the authors' release (``{"state_dict": {"module.<name>": ...}}``) or a plain state_dict;
    every tensor of ``model`` must be there with its shape.

    Raises:
        DataError: the file is missing or unreadable, or its tensors do not fit ``model``.
    """
    if path is None:
        return
    from revlight.backbones.loading import (load_state_dict_checked,
                                            state_dict_of)

    checkpoint = read_checkpoint(path)
    state = checkpoint.get("state_dict", checkpoint) if isinstance(checkpoint, dict) else checkpoint
    if isinstance(state, dict) and any(isinstance(k, str) and k.startswith(prefix) for k in state):
        state = {k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)}
    else:
        state = state_dict_of(checkpoint, path)
    load_state_dict_checked(model, state, path, name, kind)
    log.info("starting from the weights of %s", path)


def saved_step(path: Path) -> int | None:
    """The ``global_step`` of the Lightning checkpoint at ``path``, read without its tensors
    (memory-mapped), or None where there is none or it does not read."""
    if not path.is_file():
        return None
    try:
        import torch

        step = torch.load(path, map_location="cpu", mmap=True, weights_only=True).get("global_step")
    except Exception:  # a truncated or foreign file: saved again
        return None
    return int(step) if isinstance(step, int) else None


def finish_training(trainer: Any, out: Path, what: str) -> dict[str, Any]:
    """Save ``out/checkpoints/last.ckpt`` at the final step, print ``what`` with the
    validation metrics, and return the run's summary (checkpoint, steps, logged metrics)."""
    last = out / CHECKPOINTS / "last.ckpt"
    # The periodic saves may stop short of the last step (max_steps inside an epoch); every
    # rank calls this, Lightning writes it once. A finished run started again trains nothing:
    # its file stays as it is (the tasks that read it by its digest still hold).
    if saved_step(last) != trainer.global_step:
        trainer.save_checkpoint(last, weights_only=False)  # the whole state: a training resumes from it
    metrics = {k: float(v) for k, v in trainer.callback_metrics.items()}
    if trainer.is_global_zero:  # under DDP every process gets here; one tells
        print(f"{what} for {trainer.global_step} steps ({trainer.world_size} process"
              f"{'es' if trainer.world_size > 1 else ''}); checkpoint {last}")
    shown = {k: v for k, v in metrics.items() if k.startswith("val/")}
    if shown and trainer.is_global_zero:
        print("\n".join(f"  {k}: {v:.3f}" for k, v in sorted(shown.items())))
    return {"checkpoint": str(last), "steps": int(trainer.global_step), **metrics}
