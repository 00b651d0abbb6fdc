"""What several tasks share: output folders, their inputs (a proxy folder, a stereo network's
checkpoint), result files, progress."""

from __future__ import annotations

import json
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, TypeVar

from revlight.data.io import DataError, atomic_write_text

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


def require_proxies(cfg: Any, task: str) -> Path:
    """The ``proxies`` folder a task needs, checked."""
    if cfg.get("proxies") is None:
        raise DataError(Path("."), f"task={task} needs proxies=DIR (a folder of <id>.png, e.g. "
                                   f"the proxies/ of task=proxies)")
    folder = Path(cfg.proxies)
    if not folder.is_dir():
        raise DataError(folder, "proxy folder not found (run task=proxies first)")
    return folder


def load_model(cfg: Any) -> Any:
    """The backbone of ``cfg.ckpt`` in eval mode (:func:`revlight.backbones.loading.load_network`:
    a revlight checkpoint names its network; other formats take the ``backbone`` config's; a
    known checkpoint's name its downloaded, verified file and its entry's network; a pipeline
    run's folder the network it trained)."""
    from revlight.backbones.loading import load_network

    if cfg.get("ckpt") is None:
        raise DataError(Path("."), "this task needs ckpt=PATH (a train_stereo checkpoint or "
                                   "released weights with backbone=NAME)")
    return load_network(cfg.ckpt, container(cfg.get("backbone")))


def rank() -> int:
    """This process's rank under ``trainer=ddp`` (0 alone): Lightning's, read from the
    launcher's environment (the ranks it starts, SLURM's tasks)."""
    from lightning.fabric.utilities.rank_zero import rank_zero_only

    return int(getattr(rank_zero_only, "rank", 0) or 0)
