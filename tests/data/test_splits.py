"""Shipped frame lists and their reader and writer (revlight/data/splits)."""

from __future__ import annotations

import pytest

from revlight.data import splits
from revlight.data.io import DataError
from revlight.data.splits import available_splits, read_split, write_split

#: Size of the authors' list (Reversing, stereo/filenames/kitti_train_files.txt: 29000 lines,
#: all distinct frames), and the drives it spans.
KITTI_RAW_TRAIN_FRAMES = 29000
KITTI_RAW_TRAIN_DRIVES = 32

#: The KITTI raw drives that the 200 KITTI 2015 training frames come from: the drives named in
#: the KITTI 2015 devkit's mapping/train_mapping.txt (a copy is in visinf/self-mono-sf,
#: datasets/index_generator/provided/train_mapping.txt).
KITTI_2015_TRAIN_DRIVES = {
    *(f"2011_09_26/2011_09_26_drive_{n:04d}_sync" for n in (
        5, 9, 11, 13, 14, 15, 17, 18, 19, 22, 27, 28, 29, 32, 36, 46, 51, 56, 57, 59, 70, 84,
        96, 101, 104)),
    "2011_09_28/2011_09_28_drive_0002_sync",
    "2011_09_29/2011_09_29_drive_0004_sync",
    "2011_09_29/2011_09_29_drive_0071_sync",
    "2011_10_03/2011_10_03_drive_0047_sync",
}

D1 = "2011_09_26/2011_09_26_drive_0001_sync"
D2 = "2011_10_03/2011_10_03_drive_0027_sync"


# -- the shipped split ---------------------------------------------------------------------------

def test_kitti_raw_train_is_shipped():
    assert "kitti_raw_train" in available_splits()
    assert (splits.SPLITS_DIR / "kitti_raw_train.txt").is_file()


def test_kitti_raw_train_counts():
    frames = read_split("kitti_raw_train")
    assert len(frames) == KITTI_RAW_TRAIN_FRAMES
    assert len(set(frames)) == len(frames)
    assert frames == sorted(frames)
    assert len({drive for drive, _ in frames}) == KITTI_RAW_TRAIN_DRIVES
    # A few frames of the authors' list (its first lines).
    assert {("2011_09_30/2011_09_30_drive_0028_sync", 1562),
            ("2011_10_03/2011_10_03_drive_0027_sync", 3354),
            ("2011_09_30/2011_09_30_drive_0034_sync", 56)} <= set(frames)


def test_kitti_raw_train_leaves_out_the_kitti_2015_drives():
    assert len(KITTI_2015_TRAIN_DRIVES) == 29
    drives = {drive for drive, _ in read_split("kitti_raw_train")}
    assert not drives & KITTI_2015_TRAIN_DRIVES


def test_shipped_file_header_and_format():
    text = (splits.SPLITS_DIR / "kitti_raw_train.txt").read_text()
    header = [line for line in text.splitlines() if line.startswith("#")]
    body = [line for line in text.splitlines() if line and not line.startswith("#")]
    assert "ECCV 2020" in "\n".join(header) and "29000" in "\n".join(header)
    assert len(body) == KITTI_RAW_TRAIN_DRIVES
    assert [line.split()[0] for line in body] == sorted(line.split()[0] for line in body)
    assert len(text.encode()) < 20_000  # compact: the authors' list is 3.65 MB


def test_split_by_path_equals_by_name():
    assert read_split(splits.SPLITS_DIR / "kitti_raw_train.txt") == read_split("kitti_raw_train")


# -- write / read --------------------------------------------------------------------------------

def test_round_trip(tmp_path):
    frames = [(D2, 7), (D1, 3), (D1, 0), (D1, 1), (D1, 2), (D1, 5), (D2, 8), (D2, 10)]
    path = write_split(tmp_path / "s.txt", frames)
    assert read_split(path) == sorted(frames)
    body = [line for line in path.read_text().splitlines() if not line.startswith("#")]
    assert body == [f"{D1} 0-3,5", f"{D2} 7-8,10"]
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_round_trip_of_the_shipped_split(tmp_path):
    frames = read_split("kitti_raw_train")
    assert read_split(write_split(tmp_path / "again.txt", frames)) == frames


def test_write_comment_and_empty(tmp_path):
    path = write_split(tmp_path / "c.txt", [(D1, 4)], comment="first\nsecond")
    assert path.read_text() == f"# first\n# second\n{D1} 4\n"
    assert read_split(write_split(tmp_path / "e.txt", [])) == []


@pytest.mark.parametrize("frame, problem", [
    (("2011_09_26/drive_1", 0), "bad drive"),
    ((D1, -1), "bad frame index"),
    ((D1, 1.5), "bad frame index"),
    ((D1, True), "bad frame index"),
    ("oops", "(drive, index) pair"),
])
def test_write_rejects_bad_frames(tmp_path, frame, problem):
    with pytest.raises(DataError, match="bad.txt") as info:
        write_split(tmp_path / "bad.txt", [(D1, 0), frame])
    assert problem in info.value.problem
    assert not (tmp_path / "bad.txt").exists()


def test_write_rejects_a_repeated_frame(tmp_path):
    with pytest.raises(DataError, match="given twice"):
        write_split(tmp_path / "dup.txt", [(D1, 0), (D1, 0)])


# -- the original two-column format --------------------------------------------------------------

def test_reads_the_original_format(tmp_path):
    path = tmp_path / "original.txt"
    path.write_text(
        f"{D2}/image_02/data/0000003354 {D2}/image_03/data/0000003354\n"
        f"{D1}/image_02/data/0000000005.png {D1}/image_03/data/0000000005.png\r\n"
        "\n"
        f"{D1}/image_02/data/0000000000.jpg {D1}/image_03/data/0000000000.jpg\n"
        f"{D1} 1-2\n"  # formats are told apart line by line
    )
    assert read_split(path) == [(D1, 0), (D1, 1), (D1, 2), (D1, 5), (D2, 3354)]


@pytest.mark.parametrize("line, problem", [
    (f"{D1}/image_02/data/0000000005", "expected 2 columns, found 1"),
    (f"{D1}/image_03/data/0000000005 {D1}/image_02/data/0000000005", "image_02"),
    (f"{D1}/image_02/data/0000000005 {D1}/image_03/data/0000000006", "not the same frame"),
    (f"{D1}/image_02/data/0000000005 {D2}/image_03/data/0000000005", "not the same frame"),
    (f"{D1}/image_02/0000000005 {D1}/image_03/0000000005", "cannot read"),
    (f"{D1} 1-", "bad frame ranges"),
    (f"{D1} 3-1", "runs backwards"),
    (f"{D1} 0-3000000", "over 100,000 frames, far more than a drive holds"),  # not 620 MB
    (f"{D1} 0-60000,70000-130000", "range '70000-130000' makes the line list over"),
    (f"{D1} 1,,2", "bad frame ranges"),
    (f"{D1} 1 2", "expected 2 columns, found 3"),
    ("2011_09_26/2011_09_28_drive_0001_sync 1", "cannot read"),
])
def test_malformed_line_names_file_and_line(tmp_path, line, problem):
    path = tmp_path / "broken.txt"
    path.write_text(f"# header\n{D1} 0\n\n{line}\n")
    with pytest.raises(DataError) as info:
        read_split(path)
    assert info.value.path == path
    assert str(path) in str(info.value)
    assert info.value.problem.startswith("line 4: ")
    assert problem in info.value.problem


def test_repeated_frame_names_both_lines(tmp_path):
    path = tmp_path / "dup.txt"
    path.write_text(f"{D1} 0-5\n{D1}/image_02/data/0000000003 {D1}/image_03/data/0000000003\n")
    with pytest.raises(DataError, match=r"line 2: frame 3 of .* already listed on line 1"):
        read_split(path)


def test_not_text(tmp_path):
    path = tmp_path / "binary.txt"
    path.write_bytes(b"\xff\xfe\x00\x01")
    with pytest.raises(DataError, match="not a text file"):
        read_split(path)


# -- names -----------------------------------------------------------------------------------------

def test_unknown_name_lists_available_splits():
    with pytest.raises(DataError) as info:
        read_split("kitti_raw_nope")
    message = str(info.value)
    assert "kitti_raw_nope" in message and "unknown split" in message
    for name in available_splits():
        assert name in message


def test_missing_path(tmp_path):
    with pytest.raises(DataError, match="no such file"):
        read_split(tmp_path / "missing.txt")
    with pytest.raises(DataError, match="is a folder"):
        read_split(str(tmp_path) + "/")


def test_available_splits_lists_txt_files_only():
    names = available_splits()
    assert names == sorted(names)
    assert all((splits.SPLITS_DIR / f"{name}.txt").is_file() for name in names)
    assert "__init__" not in names
