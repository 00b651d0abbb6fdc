"""Training loggers chosen by the ``logger`` config group, and pictures sent to them.

``logger=NAME`` picks a registered ``logger`` (the built-ins below are Lightning's loggers,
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

Each option's settings sit under its name (``logger.wandb.offline=true``), so a list selects
several at once: ``logger=[tensorboard,csv]``. The other keys of a logger's settings are the
logger's own arguments. A ``logger`` factory
takes ``save_dir`` (the task's output_dir) and returns a Lightning ``Logger``, or None.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Mapping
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


def logger_specs(logger_cfg: Any) -> list[dict[str, Any]]:
    """The loggers a ``logger`` config names, each ``{"name": NAME, **options}``.

    The built-in options put their settings under their name (``{csv: {name: csv}}``), so
    ``logger=[tensorboard,csv]`` selects both; an option written flat (``{name: NAME, ...}``,
    as a plugin's may be) is one logger, and may sit beside them.
    """
    if logger_cfg is None:
        return []
    options = dict(logger_cfg)
    flat = {k: v for k, v in options.items()
            if not (isinstance(v, Mapping) and ("name" in v or "type" in v))}
    specs = [dict(flat)] if ("name" in flat or "type" in flat) else []
    if not specs and flat:
        raise ValueError(f"logger settings {sorted(flat)} belong to no logger: set them under "
                         f"the logger's name (logger.csv.KEY=VALUE)")
    specs += [dict(v) for k, v in options.items() if k not in flat]
    return specs


def build_logger(logger_cfg: Any, output_dir: str) -> Any:
    """The Lightning logger(s) the ``logger`` config names (registered ``logger``s), writing
    under ``output_dir``: one, a list where it names several, or False for none.

    Raises:
        RegistryError: an unknown name, listing the registered ones.
        MissingPackageError: the logger's package is not installed, with the install line.
    """
    from revlight.registry import build

    built = []
    for options in logger_specs(logger_cfg):
        name = options.pop("name", None) or options.pop("type", "none")  # type: the older key
        options = {k: v for k, v in options.items() if v is not None}
        logger = build("logger", name, save_dir=output_dir, **options)
        if logger is not None:
            built.append(logger)
    if not built:
        return False
    return built[0] if len(built) == 1 else built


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
