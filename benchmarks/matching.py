"""Time and score the traditional proxy generators side by side.

Methods: bm, bm+wild (BM/W as the BMVC 2017 program computes it, the defaults), bm+wild-torch
(the same without revlight.native's C kernels: ``native=false``, the torch code), bm+wild-own
(BM/W with revlight's own variant of every option: ``edges=valid grey=luma`` and WILD's
``apkr_mode=own ties=all med_border=valid dsm_index=exact lrc_valid=true``), sgm,
sgm-torch (the same with ``native=false``), sgm+lrc (SGM/L) and OpenCV's StereoSGBM (raw and
with the same left-right check; its default mode, 5 paths), and, raw, in its modes ``hh``
(8 paths, as sgm's default) and ``sgbm_3way`` (OpenCV's fastest), on two inputs:

- ``kitti``: KITTI-size frames (1242 x 375, max disparity 192), rendered by the synthetic
  scene generator at that size, so they come with exact ground truth;
- ``synth``: the synthetic testing split (the embedded dataset, max disparity 64).

Each method runs in its own process, so its peak memory is its own: the table gives the
growth of the resident set's peak (ru_maxrss) over its value once the data is loaded. Times
are per frame, after one warm-up frame. Accuracy columns are the Table 1 statistics against the
ground truth (Noc and All). Below the table, per input: sgm's time relative to
``opencv_sgbm_hh`` (the same 8 paths) and bm+wild's relative to ``opencv_sgbm_3way``, first
from the table, then timed in one process, the two methods alternating frame by frame
(``--paired-frames`` each, medians), which the machine's drift from process to process
cannot tilt. ``--threads`` sets OpenCV's threads too (MODE_SGBM_3WAY is parallel).

    python benchmarks/matching.py                 # the full table
    python benchmarks/matching.py --kitti-frames 1 --synth-frames 8 --methods bm bm+wild
"""

from __future__ import annotations

import sys
import time

from _common import (METHODS, SMOKE_PARAMS, PeakMemory, answer_child, apply_smoke, benchmark_parser,
                     markdown_table, run_children, set_threads, smoke_root, synth_dataset,
                     synth_root)

MAX_DISP = {"kitti": 192, "synth": 64}
#: The ``kitti`` input's frame size (height, width).
KITTI_SIZE = (375, 1242)
REFERENCE = "opencv_sgbm"
#: (method, reference): the time ratios printed below the table.
RATIOS = (("sgm", "opencv_sgbm_hh"), ("bm+wild", "opencv_sgbm_3way"))


def load_frames(data: str, count: int, size: list[int], root: str, params: dict) -> list[dict]:
    """Samples (batch of one) with ground truth for one input kind.

    Args:
        data: ``kitti`` (frames rendered at ``size``) or ``synth`` (the testing split of the
            synthetic dataset in ``root``, of parameters ``params``).
        count: frames wanted (the synthetic split may have fewer).
        size: the ``kitti`` frames' height and width.
        root, params: the ``synth`` input's dataset.
    """
    import torch

    from revlight.data.synth import render_frame

    if data == "kitti":
        frames = []
        for i in range(count):
            f = render_frame(10_000 + i, height=size[0], width=size[1])
            frames.append({
                "left": torch.from_numpy(f["left"]).permute(2, 0, 1)[None],
                "right": torch.from_numpy(f["right"]).permute(2, 0, 1)[None],
                "gt": torch.from_numpy(f["disp_occ"])[None, None],
                "gt_noc": torch.from_numpy(f["disp_noc"])[None, None],
            })
        return frames
    dataset = synth_dataset("testing", root, **params)
    return [{k: v[None] for k, v in dataset[i].items() if k != "meta"}
            for i in range(min(count, len(dataset)))]


def worker(method: str, data: str, count: int, size: list[int], max_disp: int, root: str,
           params: dict, threads: int) -> dict:
    """Run one method on one input in this process; returns its measurements."""
    import revlight
    from revlight.metrics import RegionMetrics
    from revlight.proxies.traditional import TraditionalProxy

    set_threads(threads)
    frames = load_frames(data, count + 1, size, root, params)
    matcher_cfg, filter_cfg = METHODS[method]
    matcher = revlight.build_from_config("matcher", {**matcher_cfg, "max_disp": max_disp})
    source = TraditionalProxy(matcher, filter_cfg)
    memory = PeakMemory()  # data loaded, nothing run
    source(frames[0])  # warm-up: lazy imports, allocator; not timed
    metrics = RegionMetrics(protocol="proxy")  # the proxies' own pixels (Table 1)
    times = []
    for frame in frames[1:] or frames:  # a split of one frame (a smoke run): it, once more
        start = time.perf_counter()
        proxy = source(frame)
        times.append(time.perf_counter() - start)
        metrics.update(proxy, frame["gt"], gt_noc=frame["gt_noc"])
    results = metrics.compute()
    return {
        "method": method, "data": data, "frames": len(times),
        "seconds": sum(times) / len(times),
        "peak_mb": memory.growth_mb(),
        "noc": {k: float(results["noc"][k]) for k in ("density", "d1", "epe", "bad1")},
        "all": {k: float(results["all"][k]) for k in ("density", "d1", "epe")},
    }


def paired_worker(methods: list[str], data: str, count: int, size: list[int], max_disp: int,
                  root: str, params: dict, threads: int) -> dict:
    """Time two methods in this process, alternating on the same frames; the medians."""
    import statistics

    import revlight
    from revlight.proxies.traditional import TraditionalProxy

    set_threads(threads)
    frames = load_frames(data, count + 1, size, root, params)
    sources = []
    for method in methods:
        matcher_cfg, filter_cfg = METHODS[method]
        matcher = revlight.build_from_config("matcher", {**matcher_cfg, "max_disp": max_disp})
        sources.append(TraditionalProxy(matcher, filter_cfg))
    for source in sources:
        source(frames[0])  # warm-up
    times: list[list[float]] = [[] for _ in sources]
    for frame in frames[1:] or frames:
        for source, seconds in zip(sources, times):
            start = time.perf_counter()
            source(frame)
            seconds.append(time.perf_counter() - start)
    return {"methods": methods, "data": data, "frames": len(times[0]),
            "seconds": [statistics.median(t) for t in times]}


def worker_or_pair(**job):
    """A child's job: one method's measurements, or a pair's alternating times."""
    if "methods" in job:
        return paired_worker(**job)
    return worker(**job)


def table(rows: list[dict]) -> str:
    """The markdown table of every measurement, with the time ratio to StereoSGBM."""
    reference = {r["data"]: r["seconds"] for r in rows if r["method"] == REFERENCE}
    columns = ("input", "method", "s / frame", "x SGBM", "peak MB", "density Noc %", "D1 Noc %",
               "EPE Noc", "BAD1 Noc %", "D1 All %", "EPE All")
    cells = []
    for r in rows:
        ratio = r["seconds"] / reference[r["data"]] if r["data"] in reference else float("nan")
        n, a = r["noc"], r["all"]
        cells.append((r["data"], r["method"], f"{r['seconds']:.3f}", f"{ratio:.2f}",
                      f"{r['peak_mb']:.0f}", f"{n['density']:.1f}", f"{n['d1']:.2f}",
                      f"{n['epe']:.3f}", f"{n['bad1']:.2f}", f"{a['d1']:.2f}", f"{a['epe']:.3f}"))
    return markdown_table(columns, cells, "ll" + "r" * 9)


def ratio_lines(rows: list[dict]) -> list[str]:
    """Per input, the time of each method of :data:`RATIOS` over its reference's, where the
    run measured both."""
    seconds = {(r["data"], r["method"]): r["seconds"] for r in rows}
    lines = []
    for data in dict.fromkeys(r["data"] for r in rows):
        parts = [f"{method} / {ref} = {seconds[data, method] / seconds[data, ref]:.2f}"
                 for method, ref in RATIOS if (data, method) in seconds and (data, ref) in seconds]
        if parts:
            lines.append(f"{data}: " + ", ".join(parts))
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = benchmark_parser(__doc__, "1 frame of each input at 64 x 160, max disparity 16, "
                                       "all methods in one child process", children=True)
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    parser.add_argument("--inputs", nargs="+", default=["kitti", "synth"], choices=["kitti", "synth"])
    parser.add_argument("--kitti-frames", type=int, default=3)
    parser.add_argument("--synth-frames", type=int, default=40)
    parser.add_argument("--root", default=None,
                        help="the synthetic dataset (default: data=synth's root; generated "
                             "there if missing)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--paired-frames", type=int, default=5,
                        help="frames of each ratio's alternating timing (0: none)")
    args = parser.parse_args(argv)
    if args.child:
        answer_child(args.child, worker_or_pair)
        return
    size, max_disp, params = list(KITTI_SIZE), dict(MAX_DISP), {}
    smoke = apply_smoke(args, kitti_frames=1, synth_frames=1, threads=1)
    if smoke:
        size, max_disp, params = [64, 160], {"kitti": 16, "synth": 16}, SMOKE_PARAMS
        args.root = smoke_root(args.smoke)
    root = str(synth_root() if args.root is None else args.root)
    counts = {"kitti": args.kitti_frames, "synth": args.synth_frames}
    if "synth" in args.inputs:
        synth_dataset("testing", root, generate=True, **params)  # once, before the workers
    jobs = [{"method": method, "data": data, "count": counts[data], "size": size,
             "max_disp": max_disp[data], "root": root, "params": params,
             "threads": args.threads}
            for data in args.inputs for method in args.methods]
    rows = []
    for row in run_children(__file__, jobs, together=smoke):
        rows.append(row)
        print(f"{row['data']:6s} {row['method']:16s} {row['seconds']:.3f} s/frame", file=sys.stderr)
    print(table(rows))
    lines = ratio_lines(rows)
    if lines:
        print("\n" + "\n".join(lines))
    pairs = [{"methods": list(pair), "data": data, "count": 1 if smoke else args.paired_frames,
              "size": size, "max_disp": max_disp[data], "root": root, "params": params,
              "threads": args.threads}
             for data in args.inputs for pair in RATIOS
             if args.paired_frames > 0 and all(m in args.methods for m in pair)]
    if pairs:
        print("\nTimed in one process, alternating (medians):\n")
        for pair in run_children(__file__, pairs, together=smoke):
            (method, ref), (a, b) = pair["methods"], pair["seconds"]
            print(f"- {pair['data']}: {method} / {ref} = {a / b:.2f} ({a:.3f} s against "
                  f"{b:.3f} s, {pair['frames']} frames each)")


if __name__ == "__main__":
    main()
