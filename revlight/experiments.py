"""The named experiments (``conf/experiment/``) as the table of ``docs/experiments.md``.

Each experiment file opens with one comment line, ``# Table N, <row>. Paper (KITTI 2015):
<figure>.``, and is a backbone plus a recipe (``conf/recipe/``), or another experiment with
another test dataset (Tables 4 and 7). The table lists every experiment with its table, row,
stages (from the composed config) and the paper's figure; ``tests/docs`` fails when the page
holds another.

    python -m revlight.experiments                       # print the table
    python -m revlight.experiments docs/experiments.md   # write it into the page
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass
from pathlib import Path

def _conf() -> Path:
    import revlight.conf

    return Path(revlight.conf.__file__).resolve().parent


#: The folder of the experiment configs (``conf/experiment``, installed as ``revlight.conf``).
EXPERIMENTS = _conf() / "experiment"
#: The header line and the alignment row of the table.
HEADER = ("| experiment | table | row | stages | paper (KITTI 2015) |\n"
          "|:--|:--|:--|:--|:--|")
_COMMENT = re.compile(r"^# Table (\d+), (.*?)\.(?: Paper \(KITTI 2015\): (.*?)\.)?$")


@dataclass(frozen=True)
class Experiment:
    name: str
    table: int
    row: str
    stages: str
    paper: str


def _parent(text: str) -> str | None:
    """The experiment this one is a variant of (``defaults: [psmnet_mcn_bmw]``), or None."""
    match = re.search(r"^defaults:\n\s+- ([a-z0-9_]+)\s*$", text, re.M)
    return match.group(1) if match else None


def experiments(folder: Path = EXPERIMENTS) -> list[Experiment]:
    """Every experiment in ``folder``, ordered by table, then name.

    Raises:
        ValueError: a file whose first comment line is not ``# Table N, <row>. ...``.
    """
    import revlight

    found = []
    for path in sorted(folder.glob("*.yaml")):
        text = path.read_text()
        comment = next((line for line in text.splitlines()[1:] if line.startswith("# ")), "")
        match = _COMMENT.match(comment)
        if match is None:
            raise ValueError(f"{path}: the first comment line must read '# Table N, <row>. "
                             f"Paper (KITTI 2015): <figure>.', got {comment!r}")
        parent = _parent(text)
        if parent is not None:
            stages = f"(as {parent})"
        else:
            cfg = revlight.compose([f"+experiment={path.stem}"])
            stages = ", ".join(str(s) for s in cfg.task.stages)
        found.append(Experiment(path.stem, int(match.group(1)), match.group(2), stages,
                                match.group(3) or "-"))
    return sorted(found, key=lambda e: (e.table, e.name))


def table(folder: Path = EXPERIMENTS) -> str:
    """The markdown table of :func:`experiments`."""
    rows = [f"| `{e.name}` | {e.table} | {e.row} | {e.stages} | {e.paper} |"
            for e in experiments(folder)]
    return "\n".join([HEADER, *rows])


def replace_table(page: str, new: str) -> str:
    """``page`` with its experiment table (from :data:`HEADER` to the first blank line)
    replaced by ``new``.

    Raises:
        ValueError: the page holds no such table.
    """
    start = page.find(HEADER)
    if start < 0:
        raise ValueError("the page has no experiment table (its header line is missing)")
    end = page.find("\n\n", start)
    end = len(page) if end < 0 else end
    return page[:start] + new + page[end:]


def main(argv: list[str] | None = None) -> None:
    args = sys.argv[1:] if argv is None else argv
    new = table()
    if not args:
        print(new)
        return
    page = Path(args[0])
    page.write_text(replace_table(page.read_text(), new))
    print(f"{page}: the experiment table written ({new.count(chr(10)) - 1} experiments)")


if __name__ == "__main__":
    main()
