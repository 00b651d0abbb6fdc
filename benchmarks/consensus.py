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
peak memory (growth of the process's peak resident memory on CPU; peak allocated on CUDA).
The network is the completion config's (``--width`` scales monoResMatch's channels; 1.0 is
the paper's network) with random weights: the work is the same as with trained ones.

    python benchmarks/consensus.py --frames 2 --n 50
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import torch


def peak_mb(device: torch.device) -> float:
    if device.type == "cuda":
        return torch.cuda.max_memory_allocated(device) / 2 ** 20
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def disk_consensus(net, consensus, image, proxy, folder: Path) -> tuple[torch.Tensor, int]:
    """N single inferences written as PNGs, then read back for the mean and variance."""
    from revlight.consensus import colour_jitter, pad_to_multiple, sample_points

    padded, proxy_p, (h, w) = pad_to_multiple(image, proxy, consensus.multiple)
    paths = []
    with torch.no_grad():
        for i in range(consensus.n):
            points = sample_points(proxy_p, consensus.p)
            img = colour_jitter(padded, consensus.colour_p)
            flip = bool(torch.rand(()) < consensus.flip_p)
            if flip:
                img, points = img.flip(-1), points.flip(-1)
            out = net(img, points)[-1]
            out = out.flip(-1) if flip else out
            disp = out[0, 0, :h, :w].cpu().numpy()
            path = folder / f"{i:03d}.png"
            cv2.imwrite(str(path), np.round(np.clip(disp, 0, 255.99) * 256).astype(np.uint16))
            paths.append(path)
    stack = np.stack([cv2.imread(str(p), cv2.IMREAD_UNCHANGED).astype(np.float32) / 256 for p in paths])
    mean, var = stack.mean(0), stack.var(0)
    result = np.where(var < consensus.gamma, mean, 0)
    for p in paths:
        p.unlink()
    return torch.from_numpy(result), len(paths)


METHODS = ("disk", "streaming", "streaming-cl")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=2)
    parser.add_argument("--n", type=int, default=50)
    parser.add_argument("--batch", type=int, default=10)
    parser.add_argument("--height", type=int, default=128)
    parser.add_argument("--width", type=int, default=384)
    parser.add_argument("--net-width", type=float, default=1.0, help="monoResMatch channel scale")
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--method", choices=METHODS, default=None,
                        help="measure one method in this process (default: both, one process each)")


def measure(args: argparse.Namespace) -> None:
    import revlight
    from revlight.consensus import Consensus
    from revlight.data.synth import render_frame

    device = torch.device(args.device)
    torch.manual_seed(0)
    net = revlight.build("completion", "monoresmatch", width=args.net_width).to(device).eval()
    if args.method == "streaming-cl":
        net = net.to(memory_format=torch.channels_last)
    consensus = Consensus(n=args.n, batch=args.batch, gamma=3.0, p=0.05)
    frames = []
    for seed in range(args.frames + 1):  # one warm-up frame
        f = render_frame(1000 + seed, args.height, args.width)
        image = torch.from_numpy(f["left"]).permute(2, 0, 1)[None].to(device)
        proxy = torch.from_numpy(np.where(np.random.default_rng(seed).random(f["disp_noc"].shape) < 0.12,
                                          f["disp_noc"], 0))[None, None].to(device)
        frames.append((image, proxy))

    def timed(fn) -> tuple[float, float]:
        if device.type == "cuda":
            torch.cuda.reset_peak_memory_stats(device)
        base = 0.0 if device.type == "cuda" else peak_mb(device)
        fn(*frames[0])  # warm-up
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        start = time.perf_counter()
        for image, proxy in frames[1:]:
            fn(image, proxy)
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        return (time.perf_counter() - start) / args.frames, peak_mb(device) - base

    if args.method == "disk":
        with tempfile.TemporaryDirectory() as tmp:
            seconds, mb = timed(lambda i, p: disk_consensus(net, consensus, i, p, Path(tmp)))
    else:
        seconds, mb = timed(lambda i, p: consensus(net, i, p))
    print(json.dumps({"seconds": seconds, "mb": mb}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args()
    if args.method:
        measure(args)
        return
    # Each method in its own process, so that peak memory is its own.
    rows = {}
    for method in METHODS:
        cmd = [sys.executable, __file__, "--method", method] + [
            f"--{k.replace('_', '-')}={v}" for k, v in vars(args).items() if k != "method"]
        done = subprocess.run(cmd, check=True, capture_output=True, text=True)
        rows[method] = json.loads(done.stdout.strip().splitlines()[-1])
    disk, stream = rows["disk"], rows["streaming"]
    print(f"N = {args.n}, {args.frames} frames of {args.height} x {args.width}, {args.device}, "
          f"monoResMatch width {args.net_width}\n")
    print("| method | s / frame | frames / min | x disk | files per frame | peak MB |")
    print("|:--|--:|--:|--:|--:|--:|")
    print(f"| disk (N single inferences via PNG) | {disk['seconds']:.2f} | "
          f"{60 / disk['seconds']:.2f} | 1.00 | {args.n} | {disk['mb']:.0f} |")
    for label, row in ((f"streaming (batch {args.batch})", stream),
                       ("streaming, channels-last weights", rows["streaming-cl"])):
        print(f"| {label} | {row['seconds']:.2f} | {60 / row['seconds']:.2f} | "
              f"{disk['seconds'] / row['seconds']:.2f} | 0 | {row['mb']:.0f} |")


if __name__ == "__main__":
    main()
