"""BM/W against the BMVC 2017 program's own outputs, frame by frame and option by option.

``tests/fixtures/wild/<frame>/`` holds four synthetic frames with what the authors' program
(fabiotosi92/Unsupervised-Confidence-Measures, ``-p da ds lrc apkr dsm uc med -n da ds lrc
apkr uc -t 0.4 -b 1 -d 64``) wrote for them: its integer winner-take-all disparity and its
WILD positives. For each frame this prints the share of pixels where ``matcher=bm``'s
disparity equals the program's, and the intersection over union of ``filter=wild``'s kept
pixels with the program's positives: with the defaults, with each of revlight's own variants
alone (one option changed), and with all of them at once.

    python benchmarks/wild_reference.py
    # an older revision's defaults, e.g. the BM/W before it followed the program:
    git worktree add /tmp/before 89291da
    PYTHONPATH=/tmp/before python benchmarks/wild_reference.py --defaults-only
"""

from __future__ import annotations

import sys
from pathlib import Path

from _common import ROOT, apply_smoke, benchmark_parser, markdown_table

DATA = ROOT / "tests" / "fixtures" / "wild"

#: One row per setting: (label, matcher options, filter options).
SETTINGS: list[tuple[str, dict, dict]] = [
    ("defaults", {}, {}),
    ("matcher.edges=valid", {"edges": "valid"}, {}),
    ("matcher.grey=luma", {"grey": "luma"}, {}),
    ("filter.apkr_mode=own", {}, {"apkr_mode": "own"}),
    ("filter.ties=all", {}, {"ties": "all"}),
    ("filter.med_border=valid", {}, {"med_border": "valid"}),
    ("filter.dsm_index=exact", {}, {"dsm_index": "exact"}),
    ("filter.lrc_valid=true", {}, {"lrc_valid": True}),
    ("all of revlight's variants", {"edges": "valid", "grey": "luma"},
     {"apkr_mode": "own", "ties": "all", "med_border": "valid", "dsm_index": "exact",
      "lrc_valid": True}),
]


def measure(folder: Path, matcher_options: dict, filter_options: dict) -> tuple[float, float]:
    """(share of equal disparities, IoU of the kept pixels) on one reference frame."""
    import cv2
    import torch

    import revlight
    from revlight.data.io import read_image

    left, right = (torch.from_numpy(read_image(folder / f"{side}.png")).permute(2, 0, 1)[None]
                   for side in ("left", "right"))
    max_disp = int((folder / "max_disp.txt").read_text())
    matcher = revlight.build("matcher", "bm", max_disp=max_disp, **matcher_options)
    matching = matcher(left, right)
    kept = revlight.build("filter", "wild", **filter_options)(matching, left, right, matcher)
    kept = kept[0, 0].numpy()
    program = cv2.imread(str(folder / "disparity.png"), cv2.IMREAD_UNCHANGED)
    positives = cv2.imread(str(folder / "positive_samples.png"), cv2.IMREAD_UNCHANGED) == 255
    agree = float((matching.disparity[0, 0].numpy() == program).mean())
    iou = float((kept & positives).sum() / max((kept | positives).sum(), 1))
    return agree, iou


def main(argv: list[str] | None = None) -> None:
    parser = benchmark_parser(__doc__, "every setting on the first reference frame")
    parser.add_argument("--data", type=Path, default=DATA, help="folder of reference frames")
    parser.add_argument("--defaults-only", action="store_true",
                        help="only the defaults' row (for revisions without the options)")
    args = parser.parse_args(argv)
    frames = sorted(p for p in args.data.iterdir() if p.is_dir())
    if not frames:
        raise SystemExit(f"{args.data}: no reference frames (folders)")
    if apply_smoke(args):
        frames = frames[:1]
    rows = []
    for label, matcher_options, filter_options in SETTINGS[:1] if args.defaults_only else SETTINGS:
        cells = []
        for folder in frames:
            agree, iou = measure(folder, matcher_options, filter_options)
            cells.append(f"{100 * agree:.2f} / {iou:.3f}")
        rows.append((label, *cells))
        print(f"{label}: done", file=sys.stderr, flush=True)
    columns = ("setting", *(f"{f.name}: disparity = % / IoU" for f in frames))
    print(markdown_table(columns, rows, "l" + "r" * len(frames)))


if __name__ == "__main__":
    main()
