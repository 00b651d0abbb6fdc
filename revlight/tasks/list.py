"""``task=list``: every registered component with its provider package and module."""

from __future__ import annotations

from typing import Any

from revlight import plugins
from revlight.registry import KINDS, registry


def component_rows() -> list[dict[str, str]]:
    """One row per registered component: kind, name, provider, module (kinds in order)."""
    rows = []
    for kind in KINDS:
        for entry in registry(kind).entries():
            rows.append(
                {"kind": kind, "name": entry.name, "provider": entry.provider,
                 "module": entry.module}
            )
    return rows


def listing_table(rows: list[dict[str, str]], columns: list[str]) -> str:
    """A plain-text table with a header row and aligned columns."""
    widths = {c: max([len(c)] + [len(str(r[c])) for r in rows]) for c in columns}
    line = lambda values: "  ".join(str(v).ljust(widths[c]) for c, v in zip(columns, values))  # noqa: E731
    out = [line(columns), line(["-" * widths[c] for c in columns])]
    out += [line([r[c] for c in columns]) for r in rows]
    return "\n".join(s.rstrip() for s in out)


def list_components(cfg: Any = None) -> list[dict[str, str]]:
    """Print the table of registered components (and failed plugins) and return its rows."""
    rows = component_rows()
    empty = [k for k in KINDS if not any(r["kind"] == k for r in rows)]
    print(listing_table(rows, ["kind", "name", "provider", "module"]))
    if empty:
        print(f"\nkinds with nothing registered yet: {', '.join(empty)}")
    failed = [p for p in plugins.loaded() if p.error is not None]
    for p in failed:
        print(f"\nplugin package '{p.package}' failed to load: {type(p.error).__name__}: {p.error}")
    if plugins.disabled():
        print(f"\nplugins are off ({plugins.ENV_DISABLE} is set)")
    return rows
