"""Checkpoint files: the project's one weights-only reader, and Lightning's checkpoint IO for
every Trainer revlight builds (atomic writes, the same reader).

Everything that reads a checkpoint (the stereo backbones' loader, the completion network's,
the trainings when they resume) reads it through :func:`read_checkpoint`, so nothing in a
checkpoint is ever executed and every unreadable file is one error naming it.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any

import torch

from revlight.data.io import DataError, atomic_write_bytes

#: Where a training task keeps its checkpoints, under its output_dir.
CHECKPOINTS = "checkpoints"


def read_checkpoint(path: str | os.PathLike) -> Any:
    """The object a checkpoint file holds, read weights-only onto the CPU.

    Raises:
        DataError: the file is missing or cannot be read as a weights-only checkpoint.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(path, "no such checkpoint file")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # a pickle that is not plain weights, a truncated file, ...
        raise DataError(path, f"cannot be read as a weights-only checkpoint: {exc}") from exc


def safe_checkpoint_io() -> Any:
    """Lightning's checkpoint IO for every Trainer revlight builds: checkpoints are written
    atomically in their own folder (serialised in memory, a temporary file beside the target,
    fsync, rename: a full disk or a kill leaves the previous checkpoint and no temporary file)
    and read with ``weights_only=True`` whatever torch's default or
    ``TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD`` (a checkpoint that would run code is refused); a file
    that cannot be read is a :class:`~revlight.data.io.DataError` naming it and the ways on."""
    from lightning.pytorch.plugins.io import TorchCheckpointIO

    class SafeCheckpointIO(TorchCheckpointIO):
        def save_checkpoint(self, checkpoint: dict[str, Any], path: Any,
                            storage_options: Any = None) -> None:
            buffer = io.BytesIO()
            torch.save(checkpoint, buffer)
            atomic_write_bytes(path, buffer.getvalue(), fsync=True)

        def load_checkpoint(self, path: Any, map_location: Any = None,
                            weights_only: bool | None = None) -> dict[str, Any]:
            try:
                return read_checkpoint(path)
            except DataError as exc:
                if not Path(path).is_file():
                    raise
                raise DataError(exc.path, f"{exc.problem}; start afresh "
                                            "with task.resume=false, or delete the file") from exc

    return SafeCheckpointIO()
