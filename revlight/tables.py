"""Markdown tables: the one writer of the tables revlight prints and records (metrics, the
pipeline's stages, sweep reports, the benchmarks). Plain Python, so that importing it costs
nothing (the benchmarks' measuring processes import it before their baseline).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any


def markdown_table(columns: Sequence[str], rows: Iterable[Sequence[Any]], align: str) -> str:
    """A markdown table (the tables of results, of sweeps and of docs/benchmarks.md).

    Args:
        columns: the header's cells.
        rows: each row's cells, already formatted (``str`` of each is printed).
        align: one letter a column: ``l`` (left: names, ``:--``) or ``r`` (right: numbers,
            ``--:``).

    Returns:
        The table's lines joined by newlines (no trailing newline).

    Raises:
        ValueError: ``align`` or a row has another number of cells than ``columns``.
    """
    if len(align) != len(columns) or set(align) - {"l", "r"}:
        raise ValueError(f"align {align!r}: one l or r for each of the {len(columns)} columns")
    lines = ["| " + " | ".join(columns) + " |",
             "|" + "".join(":--|" if a == "l" else "--:|" for a in align)]
    for row in rows:
        cells = [str(cell) for cell in row]
        if len(cells) != len(columns):
            raise ValueError(f"row {cells} has {len(cells)} cells, the header {len(columns)}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
