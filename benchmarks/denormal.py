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

import time

from _common import (answer_child, apply_smoke, benchmark_parser, markdown_table, require,
                     run_children, set_threads, smoke_proxies, smoke_root, smoke_stereo,
                     synth_dataset, synth_root)

MODES = ("kept", "flushed")


def measure(mode: str, ckpt: str, backbone: str | None, root: str, crop: str, batch: int,
            steps: int, threads: int) -> dict:
    """Forward + backward of the network with denormals ``kept`` or ``flushed``, in this
    process (the mode is set before its first operation).

    Args:
        mode: ``kept`` or ``flushed``.
        ckpt: a ``task=train_stereo`` checkpoint, or ``none`` (fresh weights).
        backbone: the backbone's name (None: the checkpoint's; stereodepth for ``none``).
        root: the synthetic dataset's folder.
        crop: ``height,width`` of the batch's crops.
        batch: frames in the batch (the first ones of the training split).
        steps: timed steps (after one untimed).
        threads: torch's threads.

    Returns:
        ``mode``, ``seconds`` a step and ``denormal``: the share (%) of the gradient values
        that are denormal after the last step.
    """
    import torch

    set_threads(threads)  # revlight's process settings, denormals flushed: then the mode
    torch.set_flush_denormal(mode == "flushed")

    import revlight
    from revlight.backbones.loading import backbone_from_checkpoint, read_checkpoint

    if ckpt == "none":
        net = revlight.build("backbone", backbone or "stereodepth", max_disp=64)
    else:
        checkpoint = read_checkpoint(ckpt)
        settings = dict(checkpoint["hyper_parameters"]["backbone"])
        name = settings.pop("name")
        name = backbone or name
        net = backbone_from_checkpoint(name, checkpoint, ckpt, **settings)
    net.train()
    dataset = synth_dataset("training", root, limit=batch)
    h, w = (int(v) for v in crop.split(","))

    def views(side: str) -> torch.Tensor:
        return torch.stack([dataset[i][side][:, :h, :w] for i in range(batch)])

    left, right = views("left"), views("right")
    smallest_normal = torch.finfo(torch.float32).tiny
    times, tiny, total = [], 0, 0
    for step in range(steps + 1):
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
    return {"mode": mode, "seconds": sum(times) / len(times),
            "denormal": 100 * tiny / max(total, 1)}


def main(argv: list[str] | None = None) -> None:
    parser = benchmark_parser(__doc__, "a Stereodepth trained 2 steps on toy proxies, 2 steps "
                                       "of 64 x 128 crops, both modes in one child process",
                              children=True)
    parser.add_argument("--ckpt", default=None, help="a task=train_stereo checkpoint, or none")
    parser.add_argument("--backbone", default=None,
                        help="backbone name (default: the checkpoint's; stereodepth for none)")
    parser.add_argument("--root", default=None, help="the synthetic dataset's folder")
    parser.add_argument("--crop", default="64,192", help="height,width of the batch's crops")
    parser.add_argument("--batch", type=int, default=2)
    parser.add_argument("--steps", type=int, default=5, help="timed steps per mode (after one)")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args(argv)
    if args.child:
        answer_child(args.child, measure)
        return
    require(parser, args, "ckpt")
    if apply_smoke(args, crop="64,128", steps=2, threads=1):
        args.root = smoke_root(args.smoke)
        args.ckpt = str(smoke_stereo(args.smoke, smoke_proxies(args.smoke)))
    print(f"{args.ckpt}: {args.batch} x {args.crop.replace(',', ' x ')} crops, "
          f"{args.threads} thread(s)\n")
    root = str(synth_root() if args.root is None else args.root)
    job = {"ckpt": args.ckpt, "backbone": args.backbone, "root": root, "crop": args.crop,
           "batch": args.batch, "steps": args.steps, "threads": args.threads}
    # each mode in its own process: the mode holds for every thread only if set before the
    # first operation
    rows = [(r["mode"], f"{r['seconds']:.3f}", f"{r['denormal']:.4f}%")
            for r in run_children(__file__, [{**job, "mode": m} for m in MODES])]
    print(markdown_table(("denormals", "seconds a step", "denormal gradient values"), rows, "lrr"))


if __name__ == "__main__":
    main()
