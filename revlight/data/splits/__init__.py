"""Frame lists (splits) of KITTI raw, shipped as compact text files, and their reader and writer.

A split is a sorted set of frames, each ``(drive, index)``: ``drive`` is the drive's path
under the KITTI raw root (``2011_09_26/2011_09_26_drive_0001_sync``) and ``index`` the frame
number, so that the stereo pair is ``<root>/<drive>/image_02/data/<index:010d>.png`` (left)
and ``.../image_03/data/<index:010d>.png`` (right).

The compact format, one line per drive after ``#`` comment lines::

    # any comment
    2011_09_26/2011_09_26_drive_0001_sync 0-3,5-20,22

where the ranges are comma-separated ``a-b`` (inclusive) or ``a``, decimal frame indices.
:func:`read_split` also reads the two-column lists of the original code
(``<drive>/image_02/data/0000000005 <drive>/image_03/data/0000000005``, with or without
``.png`` / ``.jpg``); the format is told apart line by line, so a file may mix both.

Shipped splits (``available_splits()``):

* ``kitti_raw_train``: the KITTI raw training frames of Aleotti et al., "Reversing the
  cycle", ECCV 2020 (29000 frames in 32 drives; see the header of the file).
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable
from numbers import Integral
from pathlib import Path

from revlight.data.io import DataError, atomic_write_text

#: The folder of the shipped splits (``<name>.txt``).
SPLITS_DIR = Path(__file__).resolve().parent

_DRIVE = r"(?P<date>\d{4}_\d\d_\d\d)/(?P=date)_drive_\d{4}_(?:sync|extract)"
_DRIVE_RE = re.compile(rf"^{_DRIVE}$")
_RANGES_RE = re.compile(r"^\d+(?:-\d+)?(?:,\d+(?:-\d+)?)*$")
_IMAGE_RE = re.compile(
    rf"^(?P<drive>{_DRIVE})/(?P<camera>image_0[0-3])/data/(?P<index>\d+)(?:\.(?:png|jpg))?$"
)

_COMPACT_HELP = "'<date>/<drive> <ranges>', e.g. '2011_09_26/2011_09_26_drive_0001_sync 0-3,5'"
_ORIGINAL_HELP = ("'<drive>/image_02/data/<frame> <drive>/image_03/data/<frame>' "
                  "(optionally .png or .jpg)")

#: A frame of a split: (drive path under the KITTI raw root, frame index).
SplitFrame = tuple[str, int]


def available_splits() -> list[str]:
    """Names of the shipped splits (the ``*.txt`` files of :data:`SPLITS_DIR`), sorted."""
    return sorted(p.stem for p in SPLITS_DIR.glob("*.txt") if p.is_file())


def _resolve(name_or_path: str | os.PathLike) -> Path:
    text = os.fspath(name_or_path)
    bare = not any(sep in text for sep in ("/", os.sep)) and not text.endswith(".txt")
    if bare and text in available_splits():
        return SPLITS_DIR / f"{text}.txt"
    path = Path(text)
    if path.is_file():
        return path
    if bare:
        names = ", ".join(available_splits()) or "none"
        raise DataError(text, f"unknown split (shipped splits: {names}); give one of "
                              "these names or the path to a split file")
    problem = "is a folder, not a file" if path.is_dir() else "no such file"
    raise DataError(path, f"{problem} (expected a split file)")


#: The most frames one line may list: far above what a drive holds (KITTI raw's longest,
#: 2011_10_03_drive_0027, has 4,544), so that a typo (0-3000000) is an error, not gigabytes.
MOST_FRAMES_A_LINE = 100_000


def _parse_ranges(text: str) -> list[int] | str:
    """The indices of ``a-b,c`` ranges, or a problem (str)."""
    indices: list[int] = []
    for part in text.split(","):
        first, _, last = part.partition("-")
        a, b = int(first), int(last or first)
        if b < a:
            return f"range '{part}' runs backwards ({a} > {b})"
        if len(indices) + b - a + 1 > MOST_FRAMES_A_LINE:
            return (f"range '{part}' makes the line list over {MOST_FRAMES_A_LINE:,} frames, "
                    "far more than a drive holds (KITTI raw's longest has 4,544): a typo?")
        indices.extend(range(a, b + 1))
    return indices


def _parse_line(tokens: list[str]) -> list[SplitFrame] | str:
    """The frames of one non-comment line, or a problem (str)."""
    if len(tokens) != 2:
        return (f"expected 2 columns, found {len(tokens)}; a line is either "
                f"{_COMPACT_HELP} or {_ORIGINAL_HELP}")
    first, second = tokens
    if _DRIVE_RE.match(first):
        if not _RANGES_RE.match(second):
            return (f"bad frame ranges '{second}' for drive {first} (expected comma-separated "
                    "'a-b' or 'a', decimal frame indices)")
        indices = _parse_ranges(second)
        if isinstance(indices, str):
            return indices
        return [(first, index) for index in indices]
    left, right = _IMAGE_RE.match(first), _IMAGE_RE.match(second)
    if left is None or right is None:
        bad = first if left is None else second
        return (f"cannot read '{bad}'; a line is either {_COMPACT_HELP} or {_ORIGINAL_HELP}")
    if (left["camera"], right["camera"]) != ("image_02", "image_03"):
        return (f"expected the left image (image_02) then the right one (image_03), found "
                f"{left['camera']} then {right['camera']}")
    if left["drive"] != right["drive"] or int(left["index"]) != int(right["index"]):
        return f"the left and right images are not the same frame: '{first}' vs '{second}'"
    return [(left["drive"], int(left["index"]))]


def read_split(name_or_path: str | os.PathLike) -> list[SplitFrame]:
    """The frames of a split, ``(drive, index)`` sorted.

    Args:
        name_or_path: a shipped split's name (``kitti_raw_train``, see
            :func:`available_splits`) or the path to a split file, in the compact format or
            the original two-column one (told apart line by line). Blank lines and lines
            starting with ``#`` are skipped.

    Raises:
        DataError: unknown split name, missing or unreadable file, a malformed line (the
            message gives the line number), or a frame listed twice.
    """
    path = _resolve(name_or_path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as error:
        raise DataError(path, f"not a text file (UTF-8): {error}") from None
    seen: dict[SplitFrame, int] = {}
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        frames = _parse_line(stripped.split())
        if isinstance(frames, str):
            raise DataError(path, f"line {number}: {frames}")
        for frame in frames:
            if frame in seen:
                raise DataError(path, f"line {number}: frame {frame[1]} of {frame[0]} is "
                                      f"already listed on line {seen[frame]}")
            seen[frame] = number
    return sorted(seen)


def _ranges(indices: list[int]) -> str:
    """Sorted unique indices as ``a-b,c`` ranges."""
    parts = []
    start = previous = indices[0]
    for index in indices[1:] + [None]:
        if index is not None and index == previous + 1:
            previous = index
            continue
        parts.append(str(start) if start == previous else f"{start}-{previous}")
        if index is not None:
            start = previous = index
    return ",".join(parts)


def format_split(frames: Iterable[SplitFrame], comment: str | None = None) -> str:
    """The compact text of ``frames`` (see :func:`write_split`)."""
    by_drive: dict[str, list[int]] = {}
    seen: set[SplitFrame] = set()
    for frame in frames:
        try:
            drive, index = frame
        except (TypeError, ValueError):
            raise ValueError(f"a frame is a (drive, index) pair, got {frame!r}") from None
        if not isinstance(drive, str) or not _DRIVE_RE.match(drive):
            raise ValueError(f"bad drive {drive!r} (expected "
                             "'<date>/<date>_drive_<NNNN>_sync', e.g. "
                             "'2011_09_26/2011_09_26_drive_0001_sync')")
        if isinstance(index, bool) or not isinstance(index, Integral) or index < 0:
            raise ValueError(f"bad frame index {index!r} of {drive} (expected an integer >= 0)")
        key = (drive, int(index))
        if key in seen:
            raise ValueError(f"frame {key[1]} of {drive} is given twice")
        seen.add(key)
        by_drive.setdefault(drive, []).append(key[1])
    lines = []
    if comment is None:
        comment = (f"revlight split: {len(seen)} frames of KITTI raw in {len(by_drive)} drives.\n"
                   "One line per drive: '<date>/<drive> <ranges>', ranges comma-separated "
                   "'a-b' (inclusive) or 'a', frame indices.")
    lines += [f"# {text}".rstrip() for text in comment.splitlines()]
    for drive in sorted(by_drive):
        lines.append(f"{drive} {_ranges(sorted(by_drive[drive]))}")
    return "\n".join(lines) + "\n"


def write_split(path: str | os.PathLike, frames: Iterable[SplitFrame],
                comment: str | None = None) -> Path:
    """Write ``frames`` (``(drive, index)`` pairs, any order) in the compact format, atomically.

    Args:
        path: the file to write.
        frames: the frames; each must appear once.
        comment: the header, written as ``#`` lines (one per line of the text); by default
            the frame and drive counts and the format.

    Raises:
        DataError: a malformed or repeated frame (nothing is written).
    """
    try:
        text = format_split(frames, comment)
    except ValueError as error:
        raise DataError(path, f"cannot write the split: {error}") from None
    return atomic_write_text(path, text)


__all__ = ["SPLITS_DIR", "available_splits", "format_split", "read_split", "write_split"]
