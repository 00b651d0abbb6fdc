"""Component registries: one :class:`Registry` per kind of component.

A registry maps a name to a component (a class or a factory function) and knows which
package provides it. Built-ins are listed lazily as ``"module:Attr"`` strings and imported
only when built, so importing revlight never imports every model. Plugins register through
:func:`register` while :mod:`revlight.plugins` loads them; that loader installs itself here
(:func:`install_loader`), so this module imports nothing of it.

The contract of every kind (what a component receives and returns, with shapes) is a
:class:`Contract` written beside that kind (``revlight.matching.base.CONTRACT``, ...; where,
:data:`revlight.catalog.CONTRACTS` says), imported when the kind's first component is built,
and checked by :meth:`Registry.build` on the object it built.
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import difflib
import functools
import importlib
import importlib.metadata
import inspect
import logging
from collections.abc import Callable, Iterator
from typing import Any

log = logging.getLogger("revlight")

#: The package currently loading (set by the plugin loader), credited with registrations.
_current_provider: contextvars.ContextVar[str | None] = contextvars.ContextVar(
    "revlight_provider", default=None
)


class RegistryError(LookupError):
    """A name is unknown to a registry, or its provider failed to load."""


class ArgumentError(TypeError):
    """A component was given an unknown keyword argument, or lacks a required one."""


class ContractError(TypeError):
    """A component was built but does not honour the contract of its kind."""


@dataclasses.dataclass
class Entry:
    """One registered component.

    Attributes:
        kind: registry kind (``"matcher"``, ...).
        name: registered name.
        target: the object, or a ``"module:Attr"`` string not imported yet.
        provider: distribution (package) name that provides it, e.g. ``"revlight-opencv"``.
    """

    kind: str
    name: str
    target: Any
    provider: str
    _lazy_module: str = dataclasses.field(default="", repr=False, compare=False)

    def __str__(self) -> str:
        return f"{self.kind} '{self.name}' from {self.provider} ({self.module})"

    @property
    def module(self) -> str:
        """The module that defines the component (known without importing it)."""
        if isinstance(self.target, str):
            return self.target.partition(":")[0]
        if self._lazy_module:  # an object loaded from "module:Attr" (a Stage instance, say)
            return self._lazy_module
        return getattr(self.target, "__module__", "?")

    @property
    def loaded(self) -> bool:
        return not isinstance(self.target, str)

    def load(self) -> Any:
        """Import a lazy target once and return the object."""
        if isinstance(self.target, str):
            module_name, _, attr = self.target.partition(":")
            try:
                obj = importlib.import_module(module_name)
                for part in attr.split("."):
                    obj = getattr(obj, part)
            except Exception as exc:
                raise RegistryError(
                    f"{self.kind} '{self.name}' (from {self.provider}) could not be imported "
                    f"from '{self.target}': {exc}"
                ) from exc
            self._lazy_module, self.target = module_name, obj
        return self.target


@dataclasses.dataclass(frozen=True)
class Contract:
    """What components of one kind receive and return, and a check of built objects."""

    doc: str
    check: Callable[[Any], bool] | None = None
    expected: str = ""
    #: What a built object becomes once checked (the filters: one that takes arrays).
    adapt: Callable[[Any], Any] | None = None


def instance_of(path: str) -> Callable[[Any], bool]:
    """A check ``isinstance(obj, <class at path>)`` that imports the class only when used."""

    def check(obj: Any) -> bool:
        module_name, _, attr = path.partition(":")
        return isinstance(obj, getattr(importlib.import_module(module_name), attr))

    return check


def _kinds() -> dict[str, str]:
    from revlight.catalog import CONTRACTS

    return CONTRACTS


#: The kinds of component, each with a registry, in the order ``task=list`` shows them.
KINDS: tuple[str, ...] = tuple(_kinds())


def load_contract(target: Contract | str | None) -> Contract:
    """A :class:`Contract`, or the one at ``"module:Attr"`` (imported now), or an empty one."""
    if target is None:
        return Contract("")
    if isinstance(target, Contract):
        return target
    module_name, _, attr = target.partition(":")
    return getattr(importlib.import_module(module_name), attr)


@functools.cache
def _module_distributions() -> dict[str, list[str]]:
    return importlib.metadata.packages_distributions()


def provider_of(module: str) -> str:
    """The distribution that ships ``module`` (its top-level package's name as a fallback)."""
    top = module.partition(".")[0]
    dists = _module_distributions().get(top)
    if not dists:  # installed after the cache was made, or not installed at all
        _module_distributions.cache_clear()
        dists = _module_distributions().get(top)
    return dists[0] if dists else top


@contextlib.contextmanager
def providing(package: str) -> Iterator[None]:
    """Credit every registration made inside the block to ``package``."""
    token = _current_provider.set(package)
    try:
        yield
    finally:
        _current_provider.reset(token)


class Registry:
    """Name -> component for one kind, with lazy built-ins and helpful errors.

    Args:
        kind: the kind of component this registry holds (``"matcher"``, ...).
        contract: what its components receive and return (a :class:`Contract`, or where one
            is, ``"module:Attr"``, imported on the first build; default: the kind's own, from
            :data:`revlight.catalog.CONTRACTS`); ``build`` checks results with it.
        builtins: ``{name: "module:Attr"}`` listed now, imported when first built.
        hook: called with no argument before any lookup (the plugin loader uses it).
    """

    def __init__(
        self,
        kind: str,
        contract: Contract | str | None = None,
        builtins: dict[str, str] | None = None,
        hook: Callable[[], None] | None = None,
    ) -> None:
        self.kind = kind
        self._contract = contract if contract is not None else _kinds().get(kind)
        self._entries: dict[str, Entry] = {}
        self._hook = hook
        for name, target in (builtins or {}).items():
            self.add(name, target, provider="revlight")

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}, {len(self._entries)} entries)"

    @property
    def contract(self) -> Contract:
        """What this kind's components receive and return (imported on first use)."""
        if not isinstance(self._contract, Contract):
            self._contract = load_contract(self._contract)
        return self._contract

    def __contains__(self, name: str) -> bool:
        self._before_lookup()
        return name in self._entries

    # -- registration -------------------------------------------------------------------
    def add(
        self, name: str, target: Any, *, provider: str | None = None, override: bool = False
    ) -> None:
        """Register ``target`` (an object or a lazy ``"module:Attr"`` string) as ``name``."""
        if not isinstance(name, str) or not name:
            raise ValueError(f"a {self.kind} name must be a non-empty string, got {name!r}")
        if isinstance(target, str) and ":" not in target:
            raise ValueError(
                f"lazy target for {self.kind} '{name}' must look like 'module:Attr', got {target!r}"
            )
        if provider is None:
            provider = _current_provider.get()
        if provider is None:
            module = target.partition(":")[0] if isinstance(target, str) else target.__module__
            provider = provider_of(module)
        old = self._entries.get(name)
        if old is not None and not override and not _same_target(old.target, target):
            raise RegistryError(
                f"{self.kind} '{name}' is already registered by {old.provider} ({old.module}); "
                f"{provider} cannot register it again (pass override=True to replace it)"
            )
        self._entries[name] = Entry(self.kind, name, target, provider)

    def register(self, name: str, target: Any = None, *, override: bool = False) -> Any:
        """Register ``target`` as ``name``, or return a decorator that does.

        Example::

            @registry.register("sad")
            class SAD(Matcher): ...
        """
        if target is not None:
            self.add(name, target, override=override)
            return target

        def decorator(obj: Any) -> Any:
            self.add(name, obj, override=override)
            return obj

        return decorator

    def remove(self, name: str) -> None:
        self._entries.pop(name, None)

    def snapshot(self) -> dict[str, Entry]:
        """A copy of the entries, without loading plugins (see :meth:`restore`)."""
        return dict(self._entries)

    def restore(self, snapshot: dict[str, Entry]) -> None:
        """Put back the entries of an earlier :meth:`snapshot`."""
        self._entries = dict(snapshot)

    # -- lookup -------------------------------------------------------------------------
    def _before_lookup(self) -> None:
        if self._hook is not None:
            self._hook()

    def available(self) -> list[str]:
        """Sorted registered names."""
        self._before_lookup()
        return sorted(self._entries)

    def entries(self) -> list[Entry]:
        self._before_lookup()
        return [self._entries[name] for name in sorted(self._entries)]

    def describe(self, name: str) -> Entry:
        """The entry of ``name``: its provider package, module and target."""
        self._before_lookup()
        try:
            return self._entries[name]
        except KeyError:
            failure = _failure_cause(self.kind, name)
            raise self._unknown(name, failure) from (failure[1] if failure else None)

    def get(self, name: str) -> Any:
        """The component registered as ``name`` (imported now if it was lazy)."""
        return self.describe(name).load()

    def build(self, name: str, /, **kwargs: Any) -> Any:
        """Build component ``name`` with keyword arguments, checked against its signature.

        Raises:
            RegistryError: ``name`` is not registered (lists names, close matches, providers).
            ArgumentError: an argument is unknown or a required one is missing (names them).
            ContractError: the result does not honour the kind's contract.
            ValueError: the component refused a value, prefixed with ``kind=name``.
        """
        entry = self.describe(name)
        factory = entry.load()
        check_arguments(factory, kwargs, f"{self.kind} '{name}' ({entry.provider})")
        log.info("building %s", entry)
        try:
            obj = factory(**kwargs)
        except ValueError as exc:
            if type(exc) is not ValueError:  # the component's own kind of error, as it is
                raise
            # a bad setting: name the component it was given to (matcher=bm: max_disp ...)
            raise ValueError(f"{self.kind}={name}: {exc}") from exc
        check = self.contract.check
        if check is not None and not check(obj):
            raise ContractError(
                f"{self.kind} '{name}' from {entry.provider} ({entry.module}) built "
                f"{type(obj).__name__}, which is not {self.contract.expected}: {self.contract.doc}"
            )
        return obj if self.contract.adapt is None else self.contract.adapt(obj)

    def _unknown(
        self, name: str, failure: tuple[str, BaseException | None] | None
    ) -> RegistryError:
        names = sorted(self._entries)
        listing = ", ".join(
            f"{n} (from {self._entries[n].provider})" if self._entries[n].provider != "revlight"
            else n
            for n in names
        ) or "none"
        close = difflib.get_close_matches(name, names, n=3, cutoff=0.6)
        close += [n for n in names if n not in close and (name in n or n in name)]
        message = f"no {self.kind} '{name}'; registered: {listing}"
        if close:
            message += "; did you mean " + " or ".join(
                f"'{n}' (from {self._entries[n].provider})" for n in close[:3]
            ) + "?"
        if failure is not None:
            message += f"; {failure[0]}"
        return RegistryError(message)


def _same_target(a: Any, b: Any) -> bool:
    if a is b:
        return True
    key = lambda t: t if isinstance(t, str) else f"{t.__module__}:{t.__qualname__}"  # noqa: E731
    try:
        return key(a) == key(b)
    except AttributeError:
        return False


@dataclasses.dataclass
class _Loader:
    """What the plugin loader (:mod:`revlight.plugins`, a layer above) installs here: how
    to load the plugins before a lookup, and why a name may be missing. The registry knows no
    more of plugins than these two calls, so the core imports nothing above it."""

    load: Callable[[], None] | None = None
    failure: Callable[[str, str], tuple[str, BaseException | None] | None] | None = None


_loader = _Loader()


def install_loader(
    load: Callable[[], None],
    failure: Callable[[str, str], tuple[str, BaseException | None] | None],
) -> None:
    """Have every registry call ``load()`` before a lookup, and ``failure(kind, name)`` to
    explain an unknown name (the plugin loader installs itself so when it is imported)."""
    _loader.load, _loader.failure = load, failure


def _failure_cause(kind: str, name: str) -> tuple[str, BaseException | None] | None:
    """Why ``name`` may be missing: a plugin that failed to load (message, its exception)."""
    return _loader.failure(kind, name) if _loader.failure is not None else None


def check_arguments(factory: Any, kwargs: dict[str, Any], what: str) -> None:
    """Reject unknown or missing keyword arguments of ``factory`` with a message naming them."""
    try:
        signature = inspect.signature(factory)
    except (TypeError, ValueError):  # builtins without a signature: let the call decide
        return
    params = [
        p for p in signature.parameters.values()
        if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD, p.POSITIONAL_ONLY)
    ]
    accepted = [p.name for p in params]
    takes_any = any(p.kind is p.VAR_KEYWORD for p in signature.parameters.values())
    unknown = [k for k in kwargs if k not in accepted]
    if unknown and not takes_any:
        hints = []
        for k in unknown:
            match = difflib.get_close_matches(k, accepted, n=1)
            if match:
                hints.append(f"'{match[0]}' for '{k}'")
        message = (
            f"{what} got unexpected argument(s) {', '.join(repr(k) for k in unknown)}; "
            f"accepted: {', '.join(accepted) or 'none'}"
        )
        if hints:
            message += f" (did you mean {', '.join(hints)}?)"
        raise ArgumentError(message)
    missing = [
        p.name for p in params
        if p.default is p.empty and p.name not in kwargs
        and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
    ]
    if missing:
        raise ArgumentError(
            f"{what} needs argument(s) {', '.join(repr(k) for k in missing)}; "
            f"accepted: {', '.join(accepted)}"
        )


# -- the registries of the running process: one per kind -------------------------------
def _autoload() -> None:
    if _loader.load is not None:
        _loader.load()


def _make_registries() -> dict[str, Registry]:
    from revlight.catalog import BUILTINS

    return {
        kind: Registry(kind, None, BUILTINS.get(kind, {}), hook=_autoload)
        for kind in KINDS
    }


REGISTRIES: dict[str, Registry] = _make_registries()


def registry(kind: str) -> Registry:
    """The registry of ``kind``; an unknown kind fails with the list of kinds."""
    try:
        return REGISTRIES[kind]
    except KeyError:
        close = difflib.get_close_matches(kind, KINDS, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise RegistryError(
            f"no component kind '{kind}'; kinds: {', '.join(KINDS)}{hint}"
        ) from None


def register(kind: str, name: str, target: Any = None, *, override: bool = False) -> Any:
    """Register a component of ``kind`` as ``name``: a decorator, or direct with ``target``.

    ``target`` may be the object or a lazy ``"module:Attr"`` string.

    Example::

        @revlight.register("matcher", "sad")
        class SAD(revlight.Matcher):
            def cost_volume(self, left, right): ...
    """
    return registry(kind).register(name, target, override=override)


def build(kind: str, name: str, /, **kwargs: Any) -> Any:
    """Build the component ``name`` of ``kind`` with keyword arguments."""
    return registry(kind).build(name, **kwargs)


def build_from_config(kind: str, cfg: Any) -> Any:
    """Build from a config node ``{name: ..., **kwargs}`` (a config group's option)."""
    from omegaconf import DictConfig, OmegaConf

    params = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
    if "name" not in params:
        raise RegistryError(f"the {kind} config has no 'name' key: {params}")
    name = params.pop("name")
    return build(kind, name, **params)


def available(kind: str) -> list[str]:
    """Sorted names registered for ``kind``."""
    return registry(kind).available()


def describe(kind: str, name: str) -> Entry:
    """Which package and module provide ``name`` of ``kind``."""
    return registry(kind).describe(name)
