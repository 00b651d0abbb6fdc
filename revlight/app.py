"""The Hydra app: ``python -m revlight [overrides]`` and the ``revlight`` script.

Configs live in the top-level ``conf/`` folder, installed as the package ``revlight.conf``;
plugin ``conf/`` folders join the search path. ``task.name`` picks the registered task.
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Sequence
from typing import Any

from omegaconf import DictConfig

from revlight.registry import registry

from revlight._hydra import CONFIG_MODULE, CONFIG_NAME, VERSION_BASE  # noqa: F401 (the app's)

log = logging.getLogger("revlight")


def process_settings() -> None:
    """What :func:`run` sets for the whole process before a task, and the benchmarks too.

    Denormal floats (below 1.2e-38 in float32) are flushed to zero on the CPU: a network
    whose activations or gradients drift into that range otherwise trains 5 to 14 times
    slower on x86 (measured: ``benchmarks/denormal.py``), for no difference in its results.
    Threads and forked processes created afterwards (the intra-op pool, loader workers)
    inherit the mode; freshly spawned interpreters do not.

    Memory freed by torch is kept for its next tensors (:func:`revlight.native.
    keep_freed_memory`; ``REVLIGHT_MALLOC=system`` leaves malloc as it is): the same
    numbers, without a page fault for every page of each new activation
    (``docs/benchmarks.md``, "Rates").
    """
    import torch

    from revlight import native

    torch.set_flush_denormal(True)  # False where unsupported; nothing else to do then
    if os.environ.get("REVLIGHT_MALLOC", "keep").lower() != "system":
        native.keep_freed_memory()


def run(cfg: DictConfig) -> Any:
    """Run the task the config names (``cfg.task.name``) and return what it returns, after
    :func:`process_settings`, under the claim of its output folder where it writes one
    (:mod:`revlight.tasks.claim`: one writer, and files tied to their settings)."""
    process_settings()
    from revlight import validation

    validation.check(cfg)
    tasks = registry("task")
    name = cfg.task.name
    entry = tasks.describe(name)
    log.info("running %s", entry)
    from revlight.tasks.claim import run_claimed

    return run_claimed(tasks.get(name), cfg)


def _run_cli(cfg: DictConfig) -> Any:
    """:func:`run`, with the user's mistakes (bad data, unknown names, bad arguments or
    values, a full disk) told in one line that names the file, the key or the name, instead of
    a traceback, and anything else in one line too (:func:`_one_line`); ``REVLIGHT_TRACEBACK=1``
    shows the traceback instead. A signal's stop is one line and the signal's exit status."""
    from lightning.pytorch.utilities.exceptions import SIGTERMException

    from revlight import stopping

    stopping.install()
    try:
        result = run(cfg)
        _end_distributed()
        return result
    except (stopping.Stopped, SIGTERMException, KeyboardInterrupt) as exc:
        if isinstance(exc, stopping.Stopped):
            where, status = str(exc), exc.status
        elif isinstance(exc, KeyboardInterrupt):  # a second Ctrl+C: at once
            where, status = "interrupted by a second SIGINT", 128 + 2
        else:
            where, status = "stopped by SIGTERM at the end of a training step", 143
        _end_progress_bars()
        print(f"error: {where}; what was written is kept, and the same command resumes",
              file=sys.stderr)
        sys.exit(status)
    except Exception as exc:
        if os.environ.get("REVLIGHT_TRACEBACK", "0").lower() in ("1", "true", "yes"):
            raise
        log.debug("failed", exc_info=True)
        _end_progress_bars()
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        sys.exit(1)


def _one_line(exc: Exception) -> str:
    """The error line of a failed run: the user's mistakes (bad data, unknown names, bad
    arguments or values, a full disk) as they are told, anything else with its kind and a
    pointer to the traceback."""
    from revlight.data.io import DataError
    from revlight.loggers import MissingPackageError
    from revlight.registry import ArgumentError, ContractError, RegistryError
    from revlight.validation import ConfigError

    if isinstance(exc, (DataError, RegistryError, ConfigError)):
        return str(exc)
    if isinstance(exc, (ContractError, ArgumentError, MissingPackageError, ValueError, OSError)):
        return f"{exc} (REVLIGHT_TRACEBACK=1 shows where)"
    text = str(exc).strip().splitlines()
    first = text[0] if text else ""
    return (f"{type(exc).__name__}: {first} (an unexpected error: REVLIGHT_TRACEBACK=1 shows "
            "where; please report it with that traceback)")


def _end_progress_bars() -> None:
    """Close the progress bars a failed task left open, so that its error line starts a line
    of its own instead of continuing a half-drawn bar."""
    try:
        from tqdm import tqdm
    except ImportError:
        return
    for bar in list(getattr(tqdm, "_instances", ())):
        bar.close()
    sys.stderr.flush()


def _end_distributed() -> None:
    """Destroy the process group a multi-process run (``trainer=ddp``) leaves behind, before
    the interpreter exits: left to the exit, gloo's threads are torn down while still
    joinable, and the process may abort ("terminate called without an active exception")
    after its work is done."""
    import torch.distributed as dist

    if dist.is_available() and dist.is_initialized():
        dist.destroy_process_group()


def main() -> None:
    """Console entry: compose the config from the command line and run its task."""
    import hydra

    from revlight._hydra import install_search_path

    install_search_path()
    from revlight._hydra import unknown_choice

    problem = unknown_choice(sys.argv[1:])
    if problem is not None:
        print(f"error: {problem}", file=sys.stderr)
        sys.exit(1)
    hydra.main(
        version_base=VERSION_BASE, config_path=f"pkg://{CONFIG_MODULE}", config_name=CONFIG_NAME
    )(_run_cli)()


def compose(overrides: Sequence[str] = (), config_name: str = CONFIG_NAME) -> DictConfig:
    """The config ``python -m revlight <overrides>`` would run, plugin configs included.

    Keys that read Hydra's runtime (``output_dir``) resolve only inside the app: pass
    ``output_dir=...`` among the overrides to use the result with :func:`run`. It works
    inside a running app too (a task composing another config).
    """
    from hydra import compose as hydra_compose

    from revlight._hydra import composing

    with composing():
        return hydra_compose(config_name=config_name, overrides=list(overrides))
