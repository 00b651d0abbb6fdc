"""BM/W against the BMVC 2017 program's own outputs on four synthetic frames.

``tests/fixtures/wild/<frame>/`` holds the stereo pair, its ``max_disp.txt``, and what the
authors' program (fabiotosi92/Unsupervised-Confidence-Measures, run as ``-p da ds lrc apkr
dsm uc med -n da ds lrc apkr uc -t 0.4 -b 1 -d 64``) wrote for it: its winner-take-all
``disparity.png`` (8-bit) and its WILD ``positive_samples.png`` (255 = kept).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

import revlight
from revlight.data.io import read_image

DATA = Path(__file__).resolve().parents[1] / "fixtures" / "wild"
FRAMES = sorted(p.name for p in DATA.iterdir() if p.is_dir())
OPTIONS = {  # each of WILD's own variants, and the one measure it may change
    "apkr_mode": ("own", "apkr"),
    "ties": ("all", "uc"),
    "med_border": ("valid", "med"),
    "dsm_index": ("exact", "dsm"),
    "lrc_valid": (True, "lrc"),
}


def load_png(path: Path) -> np.ndarray:
    cv2 = pytest.importorskip("cv2")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert image is not None, path
    return image


def frame(name: str):
    folder = DATA / name
    left, right = (torch.from_numpy(read_image(folder / f"{side}.png")).permute(2, 0, 1)[None]
                   for side in ("left", "right"))
    max_disp = int((folder / "max_disp.txt").read_text())
    return left, right, max_disp


_RUNS: dict[str, tuple] = {}


def run(name: str):
    """BM and WILD with their defaults on one frame (cached: the options test reuses it)."""
    if name not in _RUNS:
        left, right, max_disp = frame(name)
        matcher = revlight.build("matcher", "bm", max_disp=max_disp)
        matching = matcher(left, right)
        wild = revlight.build("filter", "wild")
        _RUNS[name] = (left, right, matcher, matching, wild)
    return _RUNS[name]


def test_reference_frames_are_there():
    assert len(FRAMES) == 4, FRAMES


@pytest.mark.parametrize("name", FRAMES)
def test_bm_and_wild_reproduce_the_program(name):
    left, right, matcher, matching, wild = run(name)
    disparity = matching.disparity[0, 0].numpy()
    program = load_png(DATA / name / "disparity.png")
    agree = (disparity == program).mean()
    assert agree >= 0.99, f"{name}: BM agrees with the program on {agree:.2%} of the pixels"
    kept = wild(matching, left, right, matcher)[0, 0].numpy()
    positives = load_png(DATA / name / "positive_samples.png") == 255
    iou = (kept & positives).sum() / (kept | positives).sum()
    assert iou >= 0.95, f"{name}: WILD's intersection over union with the program is {iou:.3f}"


@pytest.mark.parametrize("option", sorted(OPTIONS))
def test_each_wild_option_changes_only_its_measure(option):
    value, measure = OPTIONS[option]
    left, right, matcher, matching, wild = run(FRAMES[0])
    default = wild.confidences(matching, left, right, matcher)
    variant = revlight.build("filter", "wild", **{option: value})
    changed = variant.confidences(matching, left, right, matcher)
    assert list(changed) == list(default)
    for name in default:
        same = torch.equal(changed[name], default[name])
        assert same == (name != measure), (option, name)
    if option == "ties":  # ties also decide the top shares' cut
        assert not torch.equal(variant(matching, left, right, matcher),
                               wild(matching, left, right, matcher))
