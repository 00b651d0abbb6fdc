"""Time and score the traditional proxy generators side by side.

Methods: bm, bm+wild (BM/W as the BMVC 2017 program computes it, the defaults), bm+wild-torch
(the same without revlight.native's C kernels: ``native=false``, the torch code), bm+wild-own
(BM/W with revlight's own variant of every option: ``edges=valid grey=luma`` and WILD's
``apkr_mode=own ties=all med_border=valid dsm_index=exact lrc_valid=true``), sgm, sgm+lrc
(SGM/L) and OpenCV's StereoSGBM (raw and with the same left-right check), on two inputs:

- ``kitti``: KITTI-size frames (1242 x 375, max disparity 192), rendered by the synthetic
  scene generator at that size, so they come with exact ground truth;
- ``synth``: the synthetic testing split (the embedded dataset, max disparity 64).

Each method runs in its own process, so its peak memory is its own: the table gives the
growth of the resident set's peak (ru_maxrss) over its value once the data is loaded. Times
are per frame, after one warm-up frame. Accuracy columns are the Table 1 statistics against the
ground truth (Noc and All).

    python benchmarks/matching.py                 # the full table
    python benchmarks/matching.py --kitti-frames 1 --synth-frames 8 --methods bm bm+wild
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

#: WILD with revlight's own variant of each option that the program's defaults replace.
WILD_OWN = {"name": "wild", "apkr_mode": "own", "ties": "all", "med_border": "valid",
            "dsm_index": "exact", "lrc_valid": True}
METHODS: dict[str, tuple[dict, dict | None]] = {
    "bm": ({"name": "bm"}, None),
    "bm+wild": ({"name": "bm"}, {"name": "wild"}),
    "bm+wild-torch": ({"name": "bm", "native": False}, {"name": "wild", "native": False}),
    "bm+wild-own": ({"name": "bm", "edges": "valid", "grey": "luma"}, WILD_OWN),
    "sgm": ({"name": "sgm"}, None),
    "sgm+lrc": ({"name": "sgm"}, {"name": "lrc"}),
    "opencv_sgbm": ({"name": "opencv_sgbm"}, None),
    "opencv_sgbm+lrc": ({"name": "opencv_sgbm"}, {"name": "lrc"}),
}
MAX_DISP = {"kitti": 192, "synth": 64}
REFERENCE = "opencv_sgbm"


def load_frames(data: str, count: int, root: Path) -> list[dict]:
    """Samples (batch of one) with ground truth for one input kind."""
    import torch

    from revlight.data.synth import render_frame

    if data == "kitti":
        frames = []
        for i in range(count):
            f = render_frame(10_000 + i, height=375, width=1242)
            frames.append({
                "left": torch.from_numpy(f["left"]).permute(2, 0, 1)[None],
                "right": torch.from_numpy(f["right"]).permute(2, 0, 1)[None],
                "gt": torch.from_numpy(f["disp_occ"])[None, None],
                "gt_noc": torch.from_numpy(f["disp_noc"])[None, None],
            })
        return frames
    import revlight

    dataset = revlight.build("dataset", "synth", root=str(root), split="testing")
    return [{k: v[None] for k, v in dataset[i].items() if k != "meta"}
            for i in range(min(count, len(dataset)))]


def worker(method: str, data: str, count: int, root: Path, threads: int) -> dict:
    """Run one method on one input in this process; returns its measurements."""
    import torch

    import revlight
    from revlight.metrics import RegionMetrics
    from revlight.proxies.traditional import TraditionalProxy

    torch.set_num_threads(threads)
    frames = load_frames(data, count + 1, root)
    matcher_cfg, filter_cfg = METHODS[method]
    matcher = revlight.build_from_config("matcher", {**matcher_cfg, "max_disp": MAX_DISP[data]})
    source = TraditionalProxy(matcher, filter_cfg)
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # data loaded, nothing run
    source(frames[0])  # warm-up: lazy imports, allocator; not timed
    metrics = RegionMetrics()
    times = []
    for frame in frames[1:]:
        start = time.perf_counter()
        proxy = source(frame)
        times.append(time.perf_counter() - start)
        metrics.update(proxy, frame["gt"], gt_noc=frame["gt_noc"])
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    results = metrics.compute()
    return {
        "method": method, "data": data, "frames": len(times),
        "seconds": sum(times) / len(times),
        "peak_mb": max(peak - base, 0) / 1024,
        "noc": {k: results["noc"][k] for k in ("density", "d1", "epe", "bad1")},
        "all": {k: results["all"][k] for k in ("density", "d1", "epe")},
    }


def table(rows: list[dict]) -> str:
    """The markdown table of every measurement, with the time ratio to StereoSGBM."""
    reference = {r["data"]: r["seconds"] for r in rows if r["method"] == REFERENCE}
    head = ("| input | method | s / frame | x SGBM | peak MB | density Noc % | D1 Noc % | "
            "EPE Noc | BAD1 Noc % | D1 All % | EPE All |")
    lines = [head, "|:--|:--|" + "--:|" * 9]
    for r in rows:
        ratio = r["seconds"] / reference[r["data"]] if r["data"] in reference else float("nan")
        n, a = r["noc"], r["all"]
        lines.append(
            f"| {r['data']} | {r['method']} | {r['seconds']:.3f} | {ratio:.2f} | "
            f"{r['peak_mb']:.0f} | {n['density']:.1f} | {n['d1']:.2f} | {n['epe']:.3f} | "
            f"{n['bad1']:.2f} | {a['d1']:.2f} | {a['epe']:.3f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    parser.add_argument("--inputs", nargs="+", default=["kitti", "synth"], choices=["kitti", "synth"])
    parser.add_argument("--kitti-frames", type=int, default=3)
    parser.add_argument("--synth-frames", type=int, default=40)
    parser.add_argument("--root", type=Path, default=Path("data/synth"),
                        help="the synthetic dataset (generated there if missing)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--worker", nargs=2, metavar=("METHOD", "INPUT"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    counts = {"kitti": args.kitti_frames, "synth": args.synth_frames}
    if args.worker:
        method, data = args.worker
        print(json.dumps(worker(method, data, counts[data], args.root, args.threads)))
        return
    if "synth" in args.inputs:
        from revlight.data.synth import ensure_synth

        ensure_synth(args.root)
    rows = []
    for data in args.inputs:
        for method in args.methods:
            command = [sys.executable, __file__, "--worker", method, data, "--root",
                       str(args.root), "--threads", str(args.threads),
                       "--kitti-frames", str(args.kitti_frames),
                       "--synth-frames", str(args.synth_frames)]
            result = subprocess.run(command, capture_output=True, text=True)
            if result.returncode != 0:
                print(f"{method} on {data} failed:\n{result.stderr}", file=sys.stderr)
                continue
            rows.append(json.loads(result.stdout.strip().splitlines()[-1]))
            print(f"{data:6s} {method:16s} {rows[-1]['seconds']:.3f} s/frame", file=sys.stderr)
    print(table(rows))


if __name__ == "__main__":
    main()
