"""Training loggers chosen by the ``logger`` config group."""

from __future__ import annotations

from typing import Any

LOGGER_TYPES = ("csv", "none")


def build_logger(logger_cfg: Any, output_dir: str) -> Any:
    """A Lightning logger for ``logger.type`` (csv: CSVLogger under output_dir/logs), or False.

    Raises:
        ValueError: an unknown type, naming the known ones.
    """
    kind = logger_cfg["type"] if logger_cfg is not None else "none"
    if kind == "none":
        return False
    if kind == "csv":
        from lightning.pytorch.loggers import CSVLogger

        return CSVLogger(save_dir=output_dir, name="logs")
    raise ValueError(f"unknown logger type '{kind}'; known: {', '.join(LOGGER_TYPES)}")
