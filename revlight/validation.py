"""The config checked before any work: keys that do not exist, values of the wrong type or
out of range, each told in one line naming the key, the value and what is allowed.

:func:`check` runs before every task (``revlight.app.run``):

- **Unknown keys** under ``task`` (against the task's own config file: a mistyped
  ``+task.overwrit=true`` would otherwise be ignored) and ``trainer`` (against Lightning's
  Trainer keywords), with the closest known key. A ``data`` key that no dataset takes is the
  dataset's constructor's error already (:mod:`revlight.registry`'s argument check).
- **Types**: a key of the task's or a chosen group's config file whose default is a number
  or a bool must hold one (``consensus.n=ten`` is an error, not a crash later); the group's
  file is the option the command line chose (Hydra's choices), read directly (a few
  milliseconds, no second composition).
- **Ranges** of the counts whose wrong value runs on silently or fails deep inside
  (:data:`BOUNDS`): ``data.limit=-1`` used to drop the last frame, ``trainer.max_steps=-5``
  to fail in Lightning.
"""

from __future__ import annotations

import difflib
import functools
import inspect
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

#: Integer keys and their smallest value, with what the values mean.
BOUNDS: dict[str, tuple[int, str]] = {
    "data.limit": (0, "the first N frames; 0 or null: every frame"),
    "data.loader.batch_size": (1, "frames per batch"),
    "data.loader.num_workers": (0, "loader processes; 0: in the main process"),
    "trainer.max_steps": (-1, "training steps; -1: no limit"),
    "trainer.max_epochs": (-1, "epochs; -1: no limit"),
    "trainer.min_steps": (0, "training steps"),
    "trainer.min_epochs": (0, "epochs"),
    "trainer.devices": (-1, "devices; -1: all"),
    "trainer.num_nodes": (1, "nodes"),
    "trainer.accumulate_grad_batches": (1, "batches per optimiser step"),
    "trainer.log_every_n_steps": (1, "steps"),
    "consensus.n": (1, "MCN inferences per frame"),
    "consensus.batch": (1, "inferences run together"),
    "task.checkpoint_every": (1, "steps between checkpoints"),
    "task.num_workers": (0, "loader processes; 0: in the main process"),
    "task.batch_size": (1, "frames per batch"),
    "task.height": (1, "pixels"),
    "task.width": (1, "pixels"),
    "task.batch": (1, "pairs per batch"),
    "task.viz_every": (0, "steps; 0: none"),
    "task.val_frames": (0, "frames, or a share of them"),
}

#: Groups whose chosen option's file gives the types of their keys.
TYPED_GROUPS = ("consensus", "completion", "matcher", "filter", "backbone", "loss")


class ConfigError(ValueError):
    """A config value that cannot be used: the message names the key, the value and what is
    allowed."""


def _conf_dirs() -> list[Path]:
    from revlight import plugins

    here = Path(__file__).resolve().parent
    dirs = [p for p in (here / "conf", here.parent / "conf") if p.is_dir()][:1]
    return dirs + [Path(conf) for _, conf in plugins.conf_dirs()]


@functools.lru_cache(maxsize=None)
def _option_file(group: str, option: str, dirs: tuple[Path, ...]) -> dict[str, Any] | None:
    """The keys of ``conf/<group>/<option>.yaml`` with its defaults merged (same-group options
    and ``/base/...`` files), interpolations unresolved; None where there is no such file."""
    path = next((d / group / f"{option}.yaml" for d in dirs
                 if (d / group / f"{option}.yaml").is_file()), None)
    if path is None:
        return None
    node = OmegaConf.to_container(OmegaConf.load(path), resolve=False)
    if not isinstance(node, dict):
        return None
    merged: dict[str, Any] = {}
    for entry in node.pop("defaults", None) or []:
        if not isinstance(entry, str) or entry == "_self_":
            continue
        name, _, package = entry.partition("@")
        if name.startswith("/"):
            other_group, _, other = name.lstrip("/").rpartition("/")
        else:
            other_group, other = group, name
        if package in ("", "_here_"):
            merged |= _option_file(other_group, other, dirs) or {}
    return merged | node


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _type_problem(key: str, value: Any, default: Any) -> str | None:
    if value is None or default is None or isinstance(default, str) and "${" in default:
        return None
    if isinstance(default, bool):
        return None if isinstance(value, bool) else "true or false"
    if isinstance(default, int):  # bool, an int too, is handled above
        if isinstance(value, int) and not isinstance(value, bool):
            return None
        if isinstance(value, float) and not value.is_integer() and key.endswith("val_frames"):
            return None
        return None if isinstance(value, float) and value.is_integer() else "an integer"
    if isinstance(default, float):
        return None if _is_number(value) else "a number"
    return None


def _shown(value: Any) -> str:
    """A value as the command line writes it."""
    if isinstance(value, bool) or value is None:
        return {True: "true", False: "false", None: "null"}[value]
    return repr(value) if isinstance(value, str) else str(value)


def _closest(key: str, known: list[str]) -> str:
    near = difflib.get_close_matches(key, known, n=1)
    return f"; did you mean {near[0]}?" if near else ""


def _trainer_keys() -> list[str]:
    import lightning as L

    return [p for p in inspect.signature(L.Trainer.__init__).parameters if p != "self"]


def _choices() -> dict[str, str]:
    """The options the command line chose, per group (empty outside the app)."""
    try:
        from hydra.core.hydra_config import HydraConfig

        return {k: v for k, v in HydraConfig.get().runtime.choices.items() if isinstance(v, str)}
    except Exception:  # no Hydra run (the Python API): nothing chosen to read
        return {}


def _check_unknown(section: str, given: dict[str, Any], known: list[str], what: str) -> None:
    for key in given:
        if key not in known:
            raise ConfigError(f"{section}.{key}={_shown(given[key])}: {section} has no key '{key}' "
                              f"({what}){_closest(key, known)}")


def _check_types(section: str, given: dict[str, Any], defaults: dict[str, Any]) -> None:
    for key, value in given.items():
        if key in defaults:
            expected = _type_problem(f"{section}.{key}", value, defaults[key])
            if expected is not None:
                raise ConfigError(f"{section}.{key}={_shown(value)}: expected {expected} (its "
                                  f"default is {_shown(defaults[key])})")


def _check_bounds(cfg: DictConfig) -> None:
    for key, (low, meaning) in BOUNDS.items():
        try:
            value = OmegaConf.select(cfg, key, default=None, throw_on_missing=False)
        except Exception:  # an interpolation that does not resolve here
            continue
        if value is None or isinstance(value, bool):
            continue
        if key == "task.val_frames" and isinstance(value, float):
            continue  # a share of the frames
        if not _is_number(value) or (isinstance(value, float) and not value.is_integer()):
            raise ConfigError(f"{key}={_shown(value)}: expected an integer ({meaning})")
        if value < low:
            raise ConfigError(f"{key}={_shown(value)}: must be at least {low} ({meaning})")


def _plain(node: Any) -> dict[str, Any]:
    """A config node's keys and values, each resolved where it resolves (a key may read
    Hydra's runtime, unknown outside the app: None then)."""
    if not isinstance(node, DictConfig):
        return {}
    out: dict[str, Any] = {}
    for key in node.keys():
        try:
            value = node[key]
        except Exception:  # an interpolation that does not resolve here
            value = None
        out[str(key)] = (OmegaConf.to_container(value, resolve=False)
                         if OmegaConf.is_config(value) else value)
    return out


def check(cfg: DictConfig) -> None:
    """Check ``cfg`` before a task runs (see the module docstring).

    Raises:
        ConfigError: the first key that is unknown, of the wrong type or out of range.
    """
    dirs = tuple(_conf_dirs())
    task = cfg.get("task")
    if isinstance(task, DictConfig) and task.get("name"):
        defaults = _option_file("task", str(task.name), dirs)
        if defaults is not None:
            given = _plain(task)
            _check_unknown("task", given, list(defaults), f"task={task.name}'s keys: "
                           f"{', '.join(k for k in defaults if k != 'name')}")
            _check_types("task", given, defaults)
    trainer = cfg.get("trainer")
    if isinstance(trainer, DictConfig):
        known = _trainer_keys()
        _check_unknown("trainer", _plain(trainer), known, "a Lightning Trainer keyword")
    choices = _choices()
    for group in TYPED_GROUPS:
        node = cfg.get(group)
        option = choices.get(group)
        if isinstance(node, DictConfig) and option:
            defaults = _option_file(group, option, dirs)
            if defaults is not None:
                _check_types(group, _plain(node), defaults)
    _check_bounds(cfg)
