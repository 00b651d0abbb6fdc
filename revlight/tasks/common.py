"""What several tasks share: output folders, result files, progress."""

from __future__ import annotations

import json
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, TypeVar

from revlight.data.io import atomic_write_text

T = TypeVar("T")


def container(node: Any) -> Any:
    """A config node as plain Python (dicts, lists), interpolations resolved; None stays."""
    from omegaconf import OmegaConf

    return OmegaConf.to_container(node, resolve=True) if node is not None else None


def output_dir(cfg: Any) -> Path:
    """The task's output folder (``output_dir``), created.

    Raises:
        DataError: ``output_dir`` (or a folder above it) is a file.
    """
    from revlight.data.io import DataError

    path = Path(cfg.output_dir)
    blocking = next((p for p in (path, *path.parents) if p.exists() and not p.is_dir()), None)
    if blocking is not None:
        raise DataError(blocking, f"is a file, so output_dir={path} cannot be a folder: choose "
                                  "another output_dir")
    path.mkdir(parents=True, exist_ok=True)
    return path


def write_metrics(out: Path, results: dict[str, dict[str, float]], table: str) -> None:
    """``metrics.json`` and ``metrics.md`` of a result, atomically."""
    atomic_write_text(out / "metrics.json", json.dumps(results, indent=2, sort_keys=True) + "\n")
    atomic_write_text(out / "metrics.md", table + "\n")


def progress(items: Iterable[T], total: int, desc: str) -> Iterator[T]:
    """``items`` with a progress bar (rate and ETA) on stderr."""
    from tqdm import tqdm

    yield from tqdm(items, total=total, desc=desc, unit="frame", file=sys.stderr,
                    dynamic_ncols=True, mininterval=1.0)
