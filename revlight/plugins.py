"""Plugin discovery: entry points of the group ``revlight.plugins``.

A plugin package declares, in its ``pyproject.toml``::

    [project.entry-points."revlight.plugins"]
    mine = "revlight_mine"            # a module, or "revlight_mine:setup" (zero-argument callable)

Loading the object registers components with :func:`revlight.register`; registrations made
while it loads are credited to its distribution. A ``conf/`` folder inside the plugin's
package (``revlight_mine/conf/matcher/mine.yaml``) joins Hydra's search path, so its options
are selectable by name (``matcher=mine``).

Plugins load once, the first time a registry is queried (``REVLIGHT_NO_PLUGINS=1`` turns
that off). A plugin that fails to load gives one warning naming its package; the core keeps
working, and asking for one of its components raises an error whose cause is the failure.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import importlib.util
import logging
import os
import types
import warnings
from collections.abc import Iterable
from pathlib import Path

from revlight.registry import REGISTRIES, install_loader, providing

GROUP = "revlight.plugins"
ENV_DISABLE = "REVLIGHT_NO_PLUGINS"

log = logging.getLogger("revlight")


@dataclasses.dataclass
class Plugin:
    """One discovered plugin.

    Attributes:
        name: the entry point's name.
        package: the distribution that declares it (``revlight-opencv``).
        value: the entry point's object reference (``revlight_opencv`` or ``pkg.mod:setup``).
        conf_dir: the plugin's ``conf/`` folder of config groups, if it has one.
        error: the exception raised while loading it, or None when it loaded.
    """

    name: str
    package: str
    value: str
    conf_dir: Path | None = None
    error: BaseException | None = None

    def provides_config(self, kind: str, name: str) -> bool:
        return self.conf_dir is not None and (self.conf_dir / kind / f"{name}.yaml").is_file()


@dataclasses.dataclass
class _State:
    loaded: bool = False
    loading: bool = False
    plugins: list[Plugin] = dataclasses.field(default_factory=list)


_state = _State()


def disabled() -> bool:
    """True when ``REVLIGHT_NO_PLUGINS`` is set to a true value."""
    return os.environ.get(ENV_DISABLE, "").strip().lower() not in ("", "0", "false", "no")


def entry_points() -> list[importlib.metadata.EntryPoint]:
    """The installed entry points of the group, each once."""
    seen: dict[tuple[str, str], importlib.metadata.EntryPoint] = {}
    for ep in importlib.metadata.entry_points(group=GROUP):
        seen.setdefault((ep.name, ep.value), ep)
    return list(seen.values())


def _package_of(ep: importlib.metadata.EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    if dist is not None and dist.metadata["Name"]:
        return dist.metadata["Name"]
    return ep.value.partition(":")[0].partition(".")[0]


def _conf_dir(module: str) -> Path | None:
    """The ``conf/`` folder beside the entry point's module, or in its top-level package.

    Found without importing the plugin, so a plugin that fails to import still says which
    configs (and so which components) it would have provided.
    """
    top, _, rest = module.partition(".")
    try:
        spec = importlib.util.find_spec(top)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.submodule_search_locations:
        return None
    for location in spec.submodule_search_locations:
        base = Path(location)
        candidates = [base / Path(*rest.split(".")) / "conf"] if rest else []
        candidates.append(base / "conf")
        for conf in candidates:
            if conf.is_dir():
                return conf.resolve()
    return None


def load(eps: Iterable[importlib.metadata.EntryPoint] | None = None) -> list[Plugin]:
    """Load plugins (all installed ones by default) and remember them.

    Returns:
        The plugins loaded by this call, failures included (``Plugin.error`` set).
    """
    loaded = []
    for ep in entry_points() if eps is None else eps:
        module = ep.value.partition(":")[0].strip()
        plugin = Plugin(ep.name, _package_of(ep), ep.value, _conf_dir(module))
        before = {kind: reg.snapshot() for kind, reg in REGISTRIES.items()}
        try:
            with providing(plugin.package):
                obj = ep.load()
                if not isinstance(obj, types.ModuleType):
                    if not callable(obj):
                        raise TypeError(
                            f"entry point {ep.value!r} is neither a module nor a callable"
                        )
                    obj()
        except KeyboardInterrupt:  # the user pressed Ctrl-C: stop, as anywhere else
            raise
        except BaseException as exc:  # a broken plugin must not break the core, not even
            # by calling sys.exit() at import (SystemExit), which would end every command
            plugin.error = exc
            # Half a plugin is worse than none: drop what it registered before it failed.
            for kind, reg in REGISTRIES.items():
                reg.restore(before[kind])
            warnings.warn(
                f"revlight plugin package '{plugin.package}' (entry point {ep.name} = "
                f"{ep.value}) failed to load: {type(exc).__name__}: {exc}; its components "
                f"are unavailable",
                RuntimeWarning,
                stacklevel=2,
            )
        else:
            log.debug("loaded plugin %s from %s", ep.name, plugin.package)
        _state.plugins.append(plugin)
        loaded.append(plugin)
    return loaded


def autoload() -> None:
    """Load the installed plugins once, unless ``REVLIGHT_NO_PLUGINS`` is set."""
    if _state.loaded or _state.loading or disabled():
        return
    _state.loading = True
    try:
        load()
        _state.loaded = True
    finally:
        _state.loading = False


def loaded() -> list[Plugin]:
    """The plugins loaded so far, failures included."""
    return list(_state.plugins)


def reset() -> None:
    """Forget loaded plugins so the next query loads them again (tests use this)."""
    _state.loaded = False
    _state.loading = False
    _state.plugins.clear()


def failure_for(kind: str, name: str) -> tuple[str, BaseException | None] | None:
    """Why ``name`` of ``kind`` may be missing: plugins switched off, or a failed plugin.

    Returns:
        ``(message, exception)``: the failed plugin that ships a config for the name, or
        else every failed plugin (exception: the failure), or plugins being off (exception
        None); None when nothing explains it.
    """
    if disabled() and not _state.plugins:
        return (f"plugins are off ({ENV_DISABLE} is set), so no plugin package's components "
                f"are registered", None)
    failed = [p for p in _state.plugins if p.error is not None]
    if not failed:
        return None
    owners = [p for p in failed if p.provides_config(kind, name)]
    if owners:
        p = owners[0]
        return (
            f"{kind} '{name}' comes from plugin package '{p.package}', which failed to load: "
            f"{type(p.error).__name__}: {p.error}",
            p.error,
        )
    names = ", ".join(f"'{p.package}'" for p in failed)
    first = failed[0].error
    return (
        f"plugin package(s) {names} failed to load and may provide it: "
        f"{type(first).__name__}: {first}",
        first,
    )


def conf_dirs() -> list[tuple[str, Path]]:
    """``(package, conf folder)`` of every plugin that has one, loading plugins if needed."""
    autoload()
    return [(p.package, p.conf_dir) for p in _state.plugins if p.conf_dir is not None]


# Every registry loads the plugins before its first lookup, and asks here why a name it
# lacks may be missing; importing revlight (its __init__ imports this module) installs that.
install_loader(autoload, failure_for)
