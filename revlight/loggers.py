"""Training loggers chosen by the ``logger`` config group, and pictures sent to them.

``logger.type`` picks one of Lightning's loggers, each writing under the task's output_dir:

- ``csv`` (default): ``CSVLogger``, ``output_dir/logs/version_N/metrics.csv``; no extra
  dependency; takes no images.
- ``tensorboard``: ``TensorBoardLogger``, event files under ``output_dir/logs``
  (``pip install 'revlight[tensorboard]'``).
- ``wandb``: ``WandbLogger`` (``pip install 'revlight[wandb]'``); ``logger.offline=true``
  keeps the run on disk under ``output_dir`` (``wandb sync`` uploads it later).
- ``mlflow``: ``MLFlowLogger`` (``pip install 'revlight[mlflow]'``), tracking to
  ``logger.tracking_uri`` (null: ``output_dir/mlruns``, a local file store).
- ``none``: no logger.

The other keys of the ``logger`` config are the logger's own arguments.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

import numpy as np

LOGGER_TYPES = ("csv", "tensorboard", "wandb", "mlflow", "none")
#: The package each logger needs, and the extra that installs it.
_NEEDS = {"tensorboard": ("tensorboard", "tensorboard"), "wandb": ("wandb", "wandb"),
          "mlflow": ("mlflow", "mlflow")}


class MissingPackageError(ImportError):
    """A chosen component needs a package that is not installed (the message says how)."""


def require_package(module: str, extra: str, what: str) -> None:
    """Raise :class:`MissingPackageError` with an install hint when ``module`` is missing."""
    if importlib.util.find_spec(module) is None:
        raise MissingPackageError(
            f"{what} needs the '{module}' package, which is not installed: "
            f"pip install 'revlight[{extra}]' (or pip install {module})")


def build_logger(logger_cfg: Any, output_dir: str) -> Any:
    """A Lightning logger for ``logger.type`` writing under ``output_dir``, or False.

    Raises:
        ValueError: an unknown type, naming the known ones.
        MissingPackageError: the logger's package is not installed, with the install line.
    """
    options = dict(logger_cfg) if logger_cfg is not None else {"type": "none"}
    kind = options.pop("type", "none")
    if kind not in LOGGER_TYPES:
        raise ValueError(f"unknown logger type '{kind}'; known: {', '.join(LOGGER_TYPES)}")
    if kind == "none":
        return False
    if kind in _NEEDS:
        module, extra = _NEEDS[kind]
        require_package(module, extra, f"logger={kind}")
    options = {k: v for k, v in options.items() if v is not None}
    if kind == "csv":
        from lightning.pytorch.loggers import CSVLogger

        return CSVLogger(save_dir=output_dir, name="logs", **options)
    if kind == "tensorboard":
        from lightning.pytorch.loggers import TensorBoardLogger

        return TensorBoardLogger(save_dir=output_dir, name="logs", default_hp_metric=False,
                                 **options)
    if kind == "wandb":
        from lightning.pytorch.loggers import WandbLogger

        return WandbLogger(save_dir=output_dir, **options)
    from lightning.pytorch.loggers import MLFlowLogger

    options.setdefault("tracking_uri", (Path(output_dir).resolve() / "mlruns").as_uri())
    return MLFlowLogger(**options)


def log_image(logger: Any, tag: str, image: np.ndarray, step: int) -> bool:
    """Send an H x W x 3 uint8 picture to ``logger`` where it takes images.

    Returns:
        Whether the logger took it (CSV and none take no images).
    """
    from lightning.pytorch import loggers

    if isinstance(logger, loggers.TensorBoardLogger):
        logger.experiment.add_image(tag, image, global_step=step, dataformats="HWC")
        return True
    if isinstance(logger, loggers.WandbLogger):
        logger.log_image(key=tag, images=[image], step=step)
        return True
    if isinstance(logger, loggers.MLFlowLogger):
        logger.experiment.log_image(logger.run_id, image, f"{tag}/step_{step:07d}.png")
        return True
    return False


def takes_images(logger: Any) -> bool:
    """Whether :func:`log_image` can send pictures to ``logger``."""
    from lightning.pytorch import loggers

    return isinstance(logger, (loggers.TensorBoardLogger, loggers.WandbLogger,
                               loggers.MLFlowLogger))
