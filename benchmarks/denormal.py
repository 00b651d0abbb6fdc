"""Training-step time of a stereo network on the CPU with denormal floats kept or flushed.

Float32 values below 1.2e-38 (denormals) take a slow path on x86 CPUs. A network whose
activations or gradients drift into that range during training slows down many times over
from one step to the next, for no change in what it computes that matters. ``revlight.app.run``
therefore flushes them to zero before every task; this script measures what that buys.

It loads a ``task=train_stereo`` checkpoint (``--ckpt``; ``none``: freshly initialised
weights, which hold no denormals), takes a batch of ``--crop`` crops of the first synthetic
training frames, and times forward + backward passes (the loss: the mean of every output)
with denormals kept, then flushed, on one thread by default, each mode in its own process
(the mode is set before the first operation, so that every thread of the intra-op pool has
it). Prints one row per mode with the share of the gradient values that are denormal.

    python benchmarks/denormal.py --ckpt outputs/table3_rich_g1/mcn_bmw_arc/checkpoints/last.ckpt \\
        --root data/synth_rich
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path


def main() -> None:
    import torch

    import revlight
    from revlight.backbones.loading import backbone_from_checkpoint, read_checkpoint
    from revlight.data import io
    from revlight.data.synth import frame_id

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ckpt", required=True, help="a task=train_stereo checkpoint, or none")
    parser.add_argument("--backbone", default=None,
                        help="backbone name (default: the checkpoint's; stereodepth for none)")
    parser.add_argument("--root", default=None, help="the synthetic dataset's folder")
    parser.add_argument("--crop", default="64,192", help="height,width of the batch's crops")
    parser.add_argument("--batch", type=int, default=2)
    parser.add_argument("--steps", type=int, default=5, help="timed steps per mode (after one)")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--mode", choices=("kept", "flushed"), default=None,
                        help="measure one mode in this process (default: both, one process each)")
    args = parser.parse_args()
    if args.mode is None:
        print(f"{args.ckpt}: {args.batch} x {args.crop.replace(',', ' x ')} crops, "
              f"{args.threads} thread(s)\n")
        print("| denormals | seconds a step | denormal gradient values |")
        print("|:--|--:|--:|")
        for mode in ("kept", "flushed"):
            row = subprocess.run([sys.executable, __file__, *sys.argv[1:], "--mode", mode],
                                 check=True, capture_output=True, text=True).stdout
            print(row.strip())
        return
    torch.set_flush_denormal(args.mode == "flushed")
    torch.set_num_threads(args.threads)
    if args.ckpt == "none":
        net = revlight.build("backbone", args.backbone or "stereodepth", max_disp=64)
    else:
        checkpoint = read_checkpoint(args.ckpt)
        backbone = dict(checkpoint["hyper_parameters"]["backbone"])
        name = backbone.pop("name")
        name = args.backbone or name
        net = backbone_from_checkpoint(name, checkpoint, args.ckpt, **backbone)
    net.train()
    split = Path(args.root or revlight.compose([]).data.root) / "training"
    h, w = (int(v) for v in args.crop.split(","))

    def views(sub: str) -> torch.Tensor:
        frames = [io.read_image(split / sub / f"{frame_id(i)}.png") for i in range(args.batch)]
        return torch.stack([torch.from_numpy(f).permute(2, 0, 1)[:, :h, :w] for f in frames])

    left, right = views("image_2"), views("image_3")
    smallest_normal = torch.finfo(torch.float32).tiny
    times, tiny, total = [], 0, 0
    for step in range(args.steps + 1):
        net.zero_grad(set_to_none=True)
        start = time.perf_counter()
        loss = sum(o.mean() for o in net(left, right))
        loss.backward()
        if step:
            times.append(time.perf_counter() - start)
    for p in net.parameters():
        if p.grad is not None:
            g = p.grad.abs()
            tiny += int(((g > 0) & (g < smallest_normal)).sum())
            total += g.numel()
    print(f"| {args.mode} | {sum(times) / len(times):.3f} | {100 * tiny / max(total, 1):.4f}% |")


if __name__ == "__main__":
    main()
