"""An output folder's claim: one writer at a time, and files tied to the settings that made them.

A task that writes into ``output_dir`` runs under :func:`claimed`:

- **One writer.** The folder's lock (``output_dir/.revlight/lock``, ``filelock``'s: flock on
  POSIX, released by the kernel when its process ends, however it ends) is taken without
  waiting: a second task started into a folder in use stops at once with one line naming the
  folder and the holder's pid (``.revlight/owner.json``). Under ``trainer=ddp`` rank 0 holds
  it for the job's processes.
- **The settings that made the files.** A task that declares what its files depend on
  (:class:`Made`, attached with :func:`made_of`) records them in
  ``output_dir/.revlight/<task>.json``: the values of those config keys, resolved, with input
  files hashed by their content (a checkpoint retrained in place is other settings) and
  folders by their absolute path. A later run of the task into the folder with the same
  settings resumes, as before; with other settings it stops and names the keys that differ,
  unless it is asked to start afresh (``task.overwrite=true``; ``task.resume=false`` for a
  training). A fresh start is marked pending until it ends, so an interrupted one cannot be
  resumed as if its folder were whole: its rerun must start afresh too.

Keys that change how a task runs but not what it writes (devices, loader workers, progress,
pictures, how often a training saves, its length) are left out, so ``trainer.max_steps=2000``
continues a training that stopped at 1000.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import socket
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from revlight.data.io import DataError, atomic_write_text, read_json

log = logging.getLogger("revlight")

#: The folder of an output folder's claim: its lock, its holder and its settings records.
CLAIM_DIR = ".revlight"

#: Keys of every per-frame task that change how it runs, not its files.
FRAME_RUN_KEYS = ("data.limit", "data.loader", "data.val_split", "data.generate", "task.overwrite", "task.device",
                  "task.num_workers", "task.save_viz", "task.protocol", "task.per_image",
                  "task.max_depth", "task.baseline", "task.submission", "task.channels_last")
#: Keys of every training that change how it runs, not what it learns.
TRAIN_RUN_KEYS = ("data.loader.num_workers", "task.resume", "task.checkpoint_every",
                  "task.viz_every", "task.num_workers", "task.val_frames", "task.val_split",
                  "task.channels_last")
#: The Trainer keys that change what a training learns (its length, devices and logging
#: do not: a longer run of the same training continues it).
TRAINER_KEYS = ("trainer.precision", "trainer.accumulate_grad_batches",
                "trainer.gradient_clip_val", "trainer.gradient_clip_algorithm")


@dataclass(frozen=True)
class Made:
    """What a task's files depend on.

    Args:
        keys: dotted config keys whose resolved values make the files (``data``,
            ``task.right``).
        files: keys naming input files or folders: a file counts by its content, a folder by
            its absolute path, anything else as written (a known checkpoint's name).
        ignore: dotted keys left out of ``keys``' values (how the task runs).
        fresh: the override that starts the folder afresh (``key=value``); the task then
            replaces what is there.
    """

    keys: tuple[str, ...]
    files: tuple[str, ...] = ()
    ignore: tuple[str, ...] = FRAME_RUN_KEYS
    fresh: str = "task.overwrite=true"

    def asks_afresh(self, cfg: Any) -> bool:
        """Whether ``cfg`` asks for the fresh start (:attr:`fresh`)."""
        key, _, value = self.fresh.partition("=")
        return str(OmegaConf.select(cfg, key, default=None)).lower() == value.lower()


def made_of(made: Made | None) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Attach to a task what its files depend on (None: the folder is only locked)."""

    def attach(task: Callable[..., Any]) -> Callable[..., Any]:
        task.made_of = made  # read by revlight.tasks.claim.run_claimed
        task.claims_output = True
        return task

    return attach


def _file_identity(value: Any) -> Any:
    if not isinstance(value, str):
        return value
    path = Path(value)
    if path.is_file():
        digest = hashlib.sha256()
        with path.open("rb") as handle:
            for block in iter(lambda: handle.read(1 << 20), b""):
                digest.update(block)
        return f"file sha256:{digest.hexdigest()[:16]}"
    if path.is_dir():
        return f"folder {path.resolve()}"
    return value


def _drop(tree: dict[str, Any], dotted: str) -> None:
    *parents, last = dotted.split(".")
    node: Any = tree
    for part in parents:
        node = node.get(part) if isinstance(node, dict) else None
    if isinstance(node, dict):
        node.pop(last, None)


def settings(cfg: Any, made: Made) -> dict[str, Any]:
    """The values of ``made``'s keys in ``cfg``, flat (dotted keys), JSON-ready."""
    values: dict[str, Any] = {}
    for key in made.keys:
        node = OmegaConf.select(cfg, key, default=None)
        values[key] = OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) \
            else node
    for dotted in made.ignore:
        top, _, rest = dotted.partition(".")
        if dotted in values:
            values.pop(dotted)
        elif rest and isinstance(values.get(top), dict):
            _drop(values[top], rest)
    if isinstance(values.get("data"), dict) and isinstance(values["data"].get("root"), str):
        values["data"]["root"] = str(Path(values["data"]["root"]).resolve())
    for key in made.files:
        values[key] = _file_identity(OmegaConf.select(cfg, key, default=None))
    return _flat(values)


def _flat(tree: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(tree, dict) and tree:
        out: dict[str, Any] = {}
        for k, v in tree.items():
            out |= _flat(v, f"{prefix}{k}.")
        return out
    return {prefix.rstrip("."): json.loads(json.dumps(tree, default=str))}


def _differences(old: dict[str, Any], new: dict[str, Any], most: int = 3) -> str:
    unset = "<unset>"
    keys = [k for k in old.keys() | new.keys() if old.get(k, unset) != new.get(k, unset)]
    # the telling ones first: a component's name, then values both runs set
    keys.sort(key=lambda k: (not k.endswith("name"), k not in old or k not in new, k))
    shown = [f"{k}: {old.get(k, unset)} -> {new.get(k, unset)}" for k in keys[:most]]
    more = f", and {len(keys) - most} more" if len(keys) > most else ""
    return "; ".join(shown) + more


def _read_json(path: Path) -> dict[str, Any]:
    value = read_json(path, "revlight's record of the folder's settings")
    if not isinstance(value, dict):
        raise DataError(path, "is not revlight's record of the folder's settings (not a JSON "
                              "object): remove it if the folder's files are to be kept as they are")
    return value


#: The folders this process holds (a task running another into its own folder holds it once).
_HELD: set[Path] = set()


@contextlib.contextmanager
def locked_folder(out: Path, task: str) -> Iterator[None]:
    """Hold ``out``'s lock for ``task``, or stop at once if another process holds it.

    Raises:
        DataError: another process holds the folder (its pid and task named).
    """
    from filelock import FileLock, Timeout

    key = out.resolve()
    if key in _HELD:
        yield
        return
    claim = out / CLAIM_DIR
    claim.mkdir(parents=True, exist_ok=True)
    lock = FileLock(str(claim / "lock"), timeout=0)
    owner = claim / "owner.json"
    try:
        lock.acquire()
    except Timeout:
        holder = {}
        with contextlib.suppress(OSError, ValueError):
            holder = json.loads(owner.read_text())
        who = (f"process {holder.get('pid')} on {holder.get('host')} (task={holder.get('task')}, "
               f"since {holder.get('since')})" if holder else "another process")
        raise DataError(out, f"output folder in use by {who}: wait for it to end, or choose "
                             "another output_dir") from None
    _HELD.add(key)
    try:
        atomic_write_text(owner, json.dumps(
            {"pid": os.getpid(), "host": socket.gethostname(), "task": task,
             "since": time.strftime("%Y-%m-%d %H:%M:%S")}) + "\n")
        yield
    finally:
        _HELD.discard(key)
        owner.unlink(missing_ok=True)
        lock.release()


def check_settings(out: Path, task: str, cfg: Any, made: Made) -> tuple[Callable[[], None], bool]:
    """Compare ``cfg``'s settings with the record of ``task``'s files in ``out`` and record
    them; returns what to call once the task has ended well (it clears a pending fresh start)
    and whether the record is new.

    Raises:
        DataError: the folder holds ``task``'s files of other settings (the keys that differ
            named), or an interrupted fresh start, and ``cfg`` does not ask to start afresh.
    """
    record_path = out / CLAIM_DIR / f"{task}.json"
    now = settings(cfg, made)
    key = hashlib.sha256(json.dumps(now, sort_keys=True).encode()).hexdigest()[:16]
    afresh = made.asks_afresh(cfg)
    old = _read_json(record_path) if record_path.is_file() else None
    if old is not None and not afresh:
        if old.get("key") != key:
            raise DataError(out, f"holds the files of task={task} with other settings "
                                 f"({_differences(old.get('settings') or {}, now)}): rerun "
                                 f"with {made.fresh} to replace them, or choose another "
                                 "output_dir")
        if old.get("pending"):
            raise DataError(out, f"a fresh start of task={task} here ({made.fresh}) did not "
                                 "finish, so its files are a mix of two settings: rerun with "
                                 f"{made.fresh}")
    pending = afresh and old is not None
    record = {"task": task, "key": key, "pending": pending, "settings": now}
    if old != record:
        atomic_write_text(record_path, json.dumps(record, indent=2, sort_keys=True) + "\n")

    def ended() -> None:
        if pending:
            atomic_write_text(record_path, json.dumps(record | {"pending": False}, indent=2,
                                                      sort_keys=True) + "\n")

    return ended, old is None


def run_claimed(task: Callable[[Any], Any], cfg: Any) -> Any:
    """Run ``task`` on ``cfg``, under the claim of its ``output_dir`` where it makes one
    (:func:`made_of`): only rank 0 of a multi-process job claims."""
    if not getattr(task, "claims_output", False) or cfg.get("output_dir") is None:
        return task(cfg)
    from revlight.tasks.common import output_dir, rank

    if rank() != 0:
        return task(cfg)

    out = output_dir(cfg)
    name = str(cfg.task.name)
    with locked_folder(out, name):
        made = getattr(task, "made_of", None)
        if made is None:
            return task(cfg)
        before = _contents(out)
        ended, new = check_settings(out, name, cfg, made)
        try:
            result = task(cfg)
        except BaseException:
            if new and _contents(out) == before:
                # it failed before writing anything (a mistyped key, a missing file): the
                # settings it was given made nothing, and the corrected command starts afresh
                (out / CLAIM_DIR / f"{name}.json").unlink(missing_ok=True)
            raise
        ended()
        return result


def _contents(out: Path) -> set[str]:
    """The files under ``out`` (beside the claim's and Hydra's records and the log)."""
    skipped = {CLAIM_DIR, ".hydra"}
    found = set()
    for folder, dirs, files in os.walk(out):
        dirs[:] = [d for d in dirs if d not in skipped]
        found.update(os.path.join(folder, f) for f in files if f != "revlight.log")
    return found
