"""The stage cache: a stage's key (a hash of what it reads), its folder's ``stage.json``, and
the lock a stage runs under."""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from revlight.data.io import atomic_write_text, read_json
from revlight.tasks.common import rank

log = logging.getLogger("revlight")

STAGE_FILE = "stage.json"


#: The trainer keys hashed even when null: the two the trainer config listed as null before it
#: listed every Trainer keyword. The others are hashed only when set, so listing them (null:
#: Lightning's default) left every stage's key, and so every finished stage, as it was.
_TRAINER_NULLS_HASHED = ("val_check_interval", "gradient_clip_val")


def stage_key(stage_cfg: DictConfig, stage: str, reads: tuple[str, ...],
              upstream: dict[str, str]) -> str:
    """A short hash of what the stage reads: its task settings, the top-level keys ``reads``
    (its row's and its choices' groups), and the keys of the stages it reads from."""
    resolved = OmegaConf.to_container(stage_cfg, resolve=True)
    values = {k: resolved.get(k) for k in reads}
    if isinstance(values.get("data"), dict):
        # The scale reaches a stage through the components' configs and the schedule through
        # its settings (trainer, task, data.limit), both hashed resolved.
        values["data"] = {k: v for k, v in values["data"].items() if k != "scale"}
    if isinstance(values.get("trainer"), dict):
        values["trainer"] = {k: v for k, v in values["trainer"].items()
                             if v is not None or k in _TRAINER_NULLS_HASHED}
    values["task"] = resolved["task"]
    blob = json.dumps({"stage": stage, "reads": values, "upstream": upstream}, sort_keys=True,
                      default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:10]


def run_stage(run: Callable[[DictConfig], Any], scfg: DictConfig, stage: str, key: str,
              folder: Path, upstream: dict[str, str]) -> Any:
    """The stage's result: read from its finished folder, or computed there by ``run``."""
    marker = folder / STAGE_FILE
    done = read_json(marker, "a stage's record") if marker.is_file() else {}
    if not isinstance(done, dict):
        done = {}  # not a record: the stage runs again and writes its own
    if done.get("key") == key:
        log.info("pipeline: %s is done (%s), reused", stage, folder)
        return done.get("result")
    log.info("pipeline: running %s in %s", stage, folder)
    start = time.perf_counter()
    result = run(scfg)
    seconds = time.perf_counter() - start
    if rank() != 0:  # rank 0 records the stage
        return result
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_text(marker, json.dumps(
        {"key": key, "stage": stage, "seconds": round(seconds, 1), "upstream": upstream,
         "config": OmegaConf.to_container(scfg, resolve=True), "result": result},
        indent=2, sort_keys=True, default=str) + "\n")
    return result


@contextlib.contextmanager
def locked(path: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``path`` (another process taking it waits; ``filelock``'s
    lock, so on every platform). Lock files live
    apart from the stage folders, so a listing of the cache shows only stages. Under
    ``trainer=ddp`` only rank 0 locks: the other ranks run each stage beside it."""
    if rank() != 0:
        yield
        return
    from filelock import FileLock

    path.parent.mkdir(parents=True, exist_ok=True)
    with FileLock(str(path)):  # flock on POSIX, msvcrt on Windows
        yield
