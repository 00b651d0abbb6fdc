"""Consensus distillation: revlight's batched, streaming consensus against the disk-based way.

For a few frames of the synthetic dataset's size, both compute the consensus of N MCN
inferences (each with its own random input points, colour change and flip):

- ``streaming``: :class:`revlight.consensus.Consensus`, ``batch`` inferences at a time, mean
  and variance accumulated on the fly, nothing written per inference;
- ``streaming-cl``: the same with the network's weights channels-last (``task=distill``'s
  ``task.channels_last``, on the CPU: the layout its convolutions run fastest in);
- ``disk``: the original program's way: N single inferences, each written to disk as a
  16-bit PNG, then read back, stacked, averaged and thresholded.

Prints seconds per frame, frames per minute, the ratio, the files written per frame and the
peak memory (growth of the process's peak resident memory on CPU; of the peak allocated on
CUDA). The network is the completion config's (``--net-width`` scales monoResMatch's
channels; 1.0 is the paper's network) with random weights: the work is the same as with
trained ones.

    python benchmarks/consensus.py --frames 2 --n 50
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from _common import (PeakMemory, answer_child, apply_smoke, benchmark_parser, disk_consensus,
                     markdown_table, run_children)


METHODS = ("disk", "streaming", "streaming-cl")


def measure(method: str, frames: int, n: int, batch: int, height: int, width: int,
            net_width: float, device: str, folder: str | None = None) -> dict:
    """One method on ``frames`` frames (after one warm-up frame), in this process.

    Args:
        method: ``disk``, ``streaming`` or ``streaming-cl`` (see the module's docstring).
        frames: timed frames.
        n, batch: inferences of the consensus, and how many run at a time (streaming).
        height, width: the frames' size.
        net_width: monoResMatch's channel scale.
        device: where the network runs.
        folder: where ``disk`` writes its PNGs (None: a temporary folder).

    Returns:
        ``seconds`` per frame and ``mb``, the peak memory's growth (:class:`PeakMemory`).
    """
    import revlight
    from revlight.consensus import Consensus
    from revlight.data.synth import render_frame

    device = torch.device(device)
    torch.manual_seed(0)
    net = revlight.build("completion", "monoresmatch", width=net_width).to(device).eval()
    if method == "streaming-cl":
        net = net.to(memory_format=torch.channels_last)
    consensus = Consensus(n=n, batch=batch, gamma=3.0, p=0.05)
    inputs = []
    for seed in range(frames + 1):  # one warm-up frame
        f = render_frame(1000 + seed, height, width)
        image = torch.from_numpy(f["left"]).permute(2, 0, 1)[None].to(device)
        proxy = torch.from_numpy(np.where(np.random.default_rng(seed).random(f["disp_noc"].shape) < 0.12,
                                          f["disp_noc"], 0))[None, None].to(device)
        inputs.append((image, proxy))

    def timed(fn) -> tuple[float, float]:
        memory = PeakMemory(device)
        fn(*inputs[0])  # warm-up
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        start = time.perf_counter()
        for image, proxy in inputs[1:]:
            fn(image, proxy)
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        return (time.perf_counter() - start) / frames, memory.growth_mb()

    if method == "disk":
        with tempfile.TemporaryDirectory(dir=folder) as tmp:
            seconds, mb = timed(lambda i, p: disk_consensus(net, consensus, i, p, Path(tmp)))
    else:
        seconds, mb = timed(lambda i, p: consensus(net, i, p))
    return {"seconds": seconds, "mb": mb}


def main(argv: list[str] | None = None) -> None:
    parser = benchmark_parser(__doc__, "1 frame of 64 x 128, N = 2, monoResMatch width 0.25, "
                                       "the three methods in one child process", children=True)
    parser.add_argument("--frames", type=int, default=2)
    parser.add_argument("--n", type=int, default=50)
    parser.add_argument("--batch", type=int, default=10)
    parser.add_argument("--height", type=int, default=128)
    parser.add_argument("--width", type=int, default=384)
    parser.add_argument("--net-width", type=float, default=1.0, help="monoResMatch channel scale")
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    args = parser.parse_args(argv)
    if args.child:
        answer_child(args.child, measure)
        return
    smoke = apply_smoke(args, frames=1, n=2, batch=2, height=64, width=128, net_width=0.25)
    settings = {k: getattr(args, k) for k in ("frames", "n", "batch", "height", "width",
                                              "net_width", "device")}
    folder = str(args.smoke) if smoke else None
    # Each method in its own process, so that peak memory is its own.
    results = run_children(__file__, [{"method": m, **settings, "folder": folder} for m in METHODS],
                           together=smoke)
    rows = dict(zip(METHODS, results))
    disk, stream = rows["disk"], rows["streaming"]
    print(f"N = {args.n}, {args.frames} frames of {args.height} x {args.width}, {args.device}, "
          f"monoResMatch width {args.net_width}\n")
    cells = [("disk (N single inferences via PNG)", f"{disk['seconds']:.2f}",
              f"{60 / disk['seconds']:.2f}", "1.00", args.n, f"{disk['mb']:.0f}")]
    for label, row in ((f"streaming (batch {args.batch})", stream),
                       ("streaming, channels-last weights", rows["streaming-cl"])):
        cells.append((label, f"{row['seconds']:.2f}", f"{60 / row['seconds']:.2f}",
                      f"{disk['seconds'] / row['seconds']:.2f}", 0, f"{row['mb']:.0f}"))
    print(markdown_table(("method", "s / frame", "frames / min", "x disk", "files per frame",
                          "peak MB"), cells, "lrrrrr"))


if __name__ == "__main__":
    main()
