"""Time the deep stereo backbones: parameters, inference, one training step, peak memory.

For each backbone, two measurements, each in its own process so that its peak memory is
its own:

- eval: one B=1 pair at 384 x 1280 (KITTI's padded size), ``torch.no_grad``, eval mode;
- train: one step at 192 x 640 with batch 2 (the paper's crops): forward in training mode,
  the authors' loss (mean over outputs of w_i * smooth L1 on the valid pixels of a random
  proxy), backward, and an Adam step (lr 1e-4).

Each is run once to warm up, then timed (the mean of ``--repeats`` runs). Memory is the growth
of the process's peak resident set (``ru_maxrss``) over its value once the network is built
and the inputs made, or ``torch.cuda.max_memory_allocated`` on CUDA.

    python benchmarks/backbones.py                                  # all four, on the CPU
    python benchmarks/backbones.py --backbones stereodepth iresnet --device cuda
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

BACKBONES = ("stereodepth", "iresnet", "gwcnet", "psmnet")


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def measure(name: str, mode: str, device: str, size: tuple[int, int], batch: int,
            max_disp: int, repeats: int) -> dict:
    """One backbone, one mode, in this process: seconds per run and peak memory growth."""
    import torch
    import torch.nn.functional as F

    import revlight

    torch.manual_seed(0)
    net = revlight.build("backbone", name, max_disp=max_disp).to(device)
    params = sum(p.numel() for p in net.parameters())
    height, width = size
    left = torch.rand(batch, 3, height, width, device=device)
    right = torch.rand(batch, 3, height, width, device=device)
    proxy = torch.rand(batch, 1, height, width, device=device) * (max_disp - 1)
    proxy[torch.rand_like(proxy) < 0.2] = 0  # some invalid pixels, as in real proxies
    valid = proxy > 0
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-4, betas=(0.9, 0.999))
    cuda = device.startswith("cuda")

    def run() -> None:
        if mode == "eval":
            net.eval()
            with torch.no_grad():
                net(left, right)
        else:
            net.train()
            optimizer.zero_grad(set_to_none=True)
            outputs = net(left, right)
            losses = [w * F.smooth_l1_loss(out[valid], proxy[valid])
                      for w, out in zip(net.loss_weights, outputs)]
            torch.stack(losses).mean().backward()
            optimizer.step()
        if cuda:
            torch.cuda.synchronize()

    if cuda:
        torch.cuda.synchronize()
        torch.cuda.reset_peak_memory_stats()
        base = torch.cuda.memory_allocated() / 2**20
    else:
        base = _peak_rss_mb()
    run()  # warm-up: allocator, oneDNN primitives, Adam's state
    start = time.perf_counter()
    for _ in range(repeats):
        run()
    seconds = (time.perf_counter() - start) / repeats
    peak = torch.cuda.max_memory_allocated() / 2**20 if cuda else _peak_rss_mb()
    return {"params": params, "seconds": seconds, "memory_mb": peak - base}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backbones", nargs="+", default=list(BACKBONES), choices=BACKBONES)
    parser.add_argument("--device", default="cpu", help="cpu, cuda, cuda:1, ...")
    parser.add_argument("--eval-size", nargs=2, type=int, default=(384, 1280),
                        metavar=("H", "W"))
    parser.add_argument("--train-size", nargs=2, type=int, default=(192, 640),
                        metavar=("H", "W"))
    parser.add_argument("--batch", type=int, default=2, help="training batch size")
    parser.add_argument("--max-disp", type=int, default=192)
    parser.add_argument("--repeats", type=int, default=1, help="timed runs after the warm-up")
    parser.add_argument("--child", nargs=2, metavar=("NAME", "MODE"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)

    if args.child:
        name, mode = args.child
        size = tuple(args.eval_size if mode == "eval" else args.train_size)
        batch = 1 if mode == "eval" else args.batch
        print(json.dumps(measure(name, mode, args.device, size, batch, args.max_disp,
                                 args.repeats)))
        return

    import torch

    print(f"torch {torch.__version__}, device {args.device}, threads {torch.get_num_threads()}")
    print()
    eh, ew = args.eval_size
    th, tw = args.train_size
    memory = "peak CUDA memory" if args.device.startswith("cuda") else "peak RSS growth"
    print(f"| backbone | parameters (M) | eval {eh} x {ew}, B=1 (s) | {memory}, eval (MB) "
          f"| train step {th} x {tw}, B={args.batch} (s) | {memory}, train (MB) |")
    print("|:--|--:|--:|--:|--:|--:|")
    for name in args.backbones:
        results = {}
        for mode in ("eval", "train"):
            command = [sys.executable, __file__, "--child", name, mode, "--device", args.device,
                       "--eval-size", str(eh), str(ew), "--train-size", str(th), str(tw),
                       "--batch", str(args.batch), "--max-disp", str(args.max_disp),
                       "--repeats", str(args.repeats)]
            done = subprocess.run(command, capture_output=True, text=True)
            if done.returncode != 0:
                raise SystemExit(f"{name} {mode} failed:\n{done.stderr}")
            results[mode] = json.loads(done.stdout.strip().splitlines()[-1])
        e, t = results["eval"], results["train"]
        print(f"| {name} | {e['params'] / 1e6:.2f} | {e['seconds']:.2f} | {e['memory_mb']:.0f} "
              f"| {t['seconds']:.2f} | {t['memory_mb']:.0f} |", flush=True)


if __name__ == "__main__":
    main()
