"""Step costs on the synthetic data's frame size (128 x 384): what the CPU schedule is sized from.

MCN training steps and N = 50 consensus frames at two widths, stereo training steps at three
crop sizes and eval at full size, all with random weights and inputs. One warm-up, then the
mean of three runs (one for the consensus). Last, PSMNet's step again after one BM/W in
the same process (what a pipeline does; its C kernels' threads must leave torch's speed as
it was). Prints a markdown table.

    python benchmarks/steps.py
"""

from __future__ import annotations

import time
from collections.abc import Callable

import torch

import revlight
from revlight.consensus import Consensus


def seconds(fn: Callable[[], object], runs: int = 3) -> float:
    fn()
    start = time.perf_counter()
    for _ in range(runs):
        fn()
    return (time.perf_counter() - start) / runs


def train_step(net: torch.nn.Module, *inputs: torch.Tensor) -> Callable[[], None]:
    optimizer = torch.optim.Adam([p for p in net.parameters() if p.requires_grad], 1e-4)

    def step() -> None:
        optimizer.zero_grad()
        sum(o.abs().mean() for o in net(*inputs)).backward()
        optimizer.step()

    return step


def main() -> None:
    torch.manual_seed(0)
    rows = []
    image = torch.rand(2, 3, 128, 384)
    sparse = torch.rand(2, 1, 128, 384) * (torch.rand(2, 1, 128, 384) < 0.1) * 30
    for width in (0.25, 0.5):
        net = revlight.build("completion", "monoresmatch", width=width).train()
        rows.append((f"MCN train step, width {width}", "B2, 128 x 384",
                     seconds(train_step(net, image, sparse))))
        net.eval()
        consensus, generator = Consensus(n=50, batch=10), torch.Generator().manual_seed(0)

        def distill() -> None:
            with torch.no_grad():
                consensus(net, image[:1], sparse[:1], generator)

        rows.append((f"distill N = 50, width {width}", "one frame, 128 x 384", seconds(distill, 1)))
    for name in ("stereodepth", "psmnet"):
        net = revlight.build("backbone", name, max_disp=64).train()
        for h, w in ((128, 384), (96, 320), (64, 192)):
            pair = torch.rand(2, 3, h, w), torch.rand(2, 3, h, w)
            rows.append((f"{name} train step", f"B2, {h} x {w}", seconds(train_step(net, *pair))))
        net.eval()
        pair = torch.rand(1, 3, 128, 384), torch.rand(1, 3, 128, 384)

        def infer() -> None:
            with torch.no_grad():
                net(*pair)

        rows.append((f"{name} eval", "one pair, 128 x 384", seconds(infer)))
    matcher = revlight.build("matcher", "bm", max_disp=64)
    wild = revlight.build("filter", "wild")
    left, right = torch.rand(1, 3, 128, 384), torch.rand(1, 3, 128, 384)
    wild(matcher(left, right), left, right, matcher)
    net = revlight.build("backbone", "psmnet", max_disp=64).train()
    pair = torch.rand(2, 3, 64, 192), torch.rand(2, 3, 64, 192)
    rows.append(("psmnet train step, after one BM/W in the process", "B2, 64 x 192",
                 seconds(train_step(net, *pair))))
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads\n")
    print("| what | size | seconds |\n|:--|:--|--:|")
    for what, size, value in rows:
        print(f"| {what} | {size} | {value:.2f} |")


if __name__ == "__main__":
    main()
