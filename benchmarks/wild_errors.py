"""Where BM/W's kept pixels go wrong on synthetic scenes: textures, sensor noise, sky.

For frames of the synthetic scene generator (seeds 100.., 384 x 128, max disparity 64),
prints per setting (the dataset's mixed textures or rich texture on every surface; with or
without sensor noise) and per region (all non-occluded pixels, or those pixels without the
sky, which real benchmarks' ground truth never covers): raw BM's share of pixels off by more
than 1 px, BM/W's density, the share of its pixels off by more than 1 px, the ratio of the two
error shares (the target asks for at least 20), and how many of BM/W's wrong pixels are far
(true disparity under 3 px) or sky.

    python benchmarks/wild_errors.py --frames 10
"""

from __future__ import annotations

import sys

import torch

from _common import apply_smoke, benchmark_parser, markdown_table

#: (height, width, max disparity) of the frames: the synthetic dataset's, and --smoke's.
SIZE, SMOKE_SIZE = (128, 384, 64), (64, 128, 16)


def measure(frames: int, photometric: bool, textures: str, with_sky: bool,
            size: tuple[int, int, int] = SIZE) -> dict[str, float]:
    """BM and BM/W on ``frames`` frames (seeds 100..) rendered with these settings.

    Args:
        frames: how many frames.
        photometric: with the dataset's sensor noise.
        textures: ``mixed`` (the dataset's) or ``rich``.
        with_sky: count the sky's pixels too.
        size: the frames' height and width, and BM's max disparity.

    Returns:
        The shares (%) of the table's columns and the error ratio.
    """
    import revlight
    from revlight.data.synth import render_frame

    height, width, max_disp = size
    matcher = revlight.build("matcher", "bm", max_disp=max_disp)
    wild = revlight.build("filter", "wild")
    raw = raw_bad = kept = kept_bad = far = sky = 0
    for seed in range(100, 100 + frames):
        f = render_frame(seed, height, width, photometric=photometric, textures=textures)
        # As stored in the dataset: 8-bit images.
        view = lambda a: (torch.from_numpy(a).permute(2, 0, 1)[None] * 255).round() / 255  # noqa: E731
        left, right = view(f["left"]), view(f["right"])
        gt = torch.from_numpy(f["disp_noc"])[None, None]
        surface = torch.from_numpy(f["surface"])[None, None]
        region = (gt > 0) & ((surface > 0) | with_sky)
        matching = matcher(left, right)
        mask = wild(matching, left, right, matcher) & region
        wrong = (matching.disparity - gt).abs() > 1
        raw += int(region.sum())
        raw_bad += int((wrong & region).sum())
        kept += int(mask.sum())
        kept_bad += int((wrong & mask).sum())
        far += int((wrong & mask & (gt < 3)).sum())
        sky += int((wrong & mask & (surface == 0)).sum())
    return {
        "raw_bad": 100 * raw_bad / raw, "density": 100 * kept / raw,
        "kept_bad": 100 * kept_bad / max(kept, 1),
        "ratio": (raw_bad / raw) / max(kept_bad / max(kept, 1), 1e-9),
        "far": 100 * far / max(kept_bad, 1), "sky": 100 * sky / max(kept_bad, 1),
    }


def main(argv: list[str] | None = None) -> None:
    parser = benchmark_parser(__doc__, "1 frame of 64 x 128, max disparity 16, every row")
    parser.add_argument("--frames", type=int, default=10)
    args = parser.parse_args(argv)
    size = SMOKE_SIZE if apply_smoke(args, frames=1) else SIZE
    rows = []
    for textures in ("mixed", "rich"):
        for photometric in (True, False):
            for with_sky in (True, False):
                r = measure(args.frames, photometric, textures, with_sky, size)
                name = "with sensor noise" if photometric else "noise-free"
                region = "all" if with_sky else "without sky"
                rows.append((textures, name, region, f"{r['raw_bad']:.1f}", f"{r['density']:.1f}",
                             f"{r['kept_bad']:.2f}", f"{r['ratio']:.1f}", f"{r['far']:.0f}",
                             f"{r['sky']:.0f}"))
                print(f"{textures}, {name}, {region}: done", file=sys.stderr, flush=True)
    print(markdown_table(("textures", "images", "pixels", "raw BM > 1 px %", "BM/W density %",
                          "BM/W > 1 px %", "ratio", "wrong ones far (< 3 px) %",
                          "wrong ones on sky %"), rows, "lllrrrrrr"))


if __name__ == "__main__":
    main()
