"""Training loggers chosen by the ``logger`` config group, and pictures sent to them.

``logger.name`` picks a registered ``logger`` (the built-ins below are Lightning's loggers,
each writing under the task's output_dir; a plugin may register more):

- ``csv`` (default): ``CSVLogger``, ``output_dir/logs/version_N/metrics.csv``; no extra
  dependency; takes no images.
- ``tensorboard``: ``TensorBoardLogger``, event files under ``output_dir/logs``
  (``pip install 'revlight[tensorboard]'``).
- ``wandb``: ``WandbLogger`` (``pip install 'revlight[wandb]'``); ``logger.offline=true``
  keeps the run on disk under ``output_dir`` (``wandb sync`` uploads it later).
- ``mlflow``: ``MLFlowLogger`` (``pip install 'revlight[mlflow]'``), tracking to
  ``logger.tracking_uri`` (null: ``output_dir/mlruns``, a local file store).
- ``none``: no logger.

The other keys of the ``logger`` config are the logger's own arguments. A ``logger`` factory
takes ``save_dir`` (the task's output_dir) and returns a Lightning ``Logger``, or None.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

import numpy as np

from revlight.registry import Contract, instance_of

#: The contract of the ``logger`` kind, checked on every logger the registry builds.
CONTRACT = Contract(
    "logger(save_dir: the task's output_dir, **options) -> a Lightning Logger writing under"
    " save_dir, or None for no logger.",
    lambda obj: obj is None or instance_of("lightning.pytorch.loggers:Logger")(obj),
    "a lightning.pytorch.loggers.Logger or None",
)


class MissingPackageError(ImportError):
    """A chosen component needs a package that is not installed (the message says how)."""


def require_package(module: str, extra: str, what: str) -> None:
    """Raise :class:`MissingPackageError` with an install hint when ``module`` is missing."""
    if importlib.util.find_spec(module) is None:
        raise MissingPackageError(
            f"{what} needs the '{module}' package, which is not installed: "
            f"pip install 'revlight[{extra}]' (or pip install {module})")


def build_logger(logger_cfg: Any, output_dir: str) -> Any:
    """The Lightning logger the ``logger`` config names (a registered ``logger``), writing
    under ``output_dir``, or False for none.

    Raises:
        RegistryError: an unknown name, listing the registered ones.
        MissingPackageError: the logger's package is not installed, with the install line.
    """
    from revlight.registry import build

    options = dict(logger_cfg) if logger_cfg is not None else {"name": "none"}
    name = options.pop("name", None) or options.pop("type", "none")  # type: the older key
    options = {k: v for k, v in options.items() if v is not None}
    return build("logger", name, save_dir=output_dir, **options) or False


def _needs(name: str) -> None:
    """The logger ``name`` needs the package of that name, installed by the extra of that name."""
    require_package(name, name, f"logger={name}")


def csv(save_dir: str, **options: Any) -> Any:
    """``CSVLogger``: ``<save_dir>/logs/version_N/metrics.csv``; takes no images."""
    from lightning.pytorch.loggers import CSVLogger

    return CSVLogger(save_dir=save_dir, name="logs", **options)


def tensorboard(save_dir: str, **options: Any) -> Any:
    """``TensorBoardLogger``: event files under ``<save_dir>/logs``."""
    _needs("tensorboard")
    from lightning.pytorch.loggers import TensorBoardLogger

    return TensorBoardLogger(save_dir=save_dir, name="logs", default_hp_metric=False,
                             **options)


def wandb(save_dir: str, run_name: str | None = None, **options: Any) -> Any:
    """``WandbLogger`` with its files under ``save_dir``; ``run_name`` is its ``name``."""
    _needs("wandb")
    from lightning.pytorch.loggers import WandbLogger

    return WandbLogger(save_dir=save_dir, name=run_name, **options)


def mlflow(save_dir: str, tracking_uri: str | None = None, **options: Any) -> Any:
    """``MLFlowLogger``, tracking to ``tracking_uri`` (None: ``<save_dir>/mlruns``)."""
    _needs("mlflow")
    from lightning.pytorch.loggers import MLFlowLogger

    return MLFlowLogger(
        tracking_uri=tracking_uri or (Path(save_dir).resolve() / "mlruns").as_uri(), **options)


def none(save_dir: str) -> None:
    """No logger."""
    return None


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
