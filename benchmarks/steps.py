"""Step costs on the synthetic data's frame size (128 x 384): what the CPU schedule is sized from.

MCN training steps and N = 50 consensus frames at two widths, stereo training steps at three
crop sizes and eval at full size, all with random weights and inputs. One warm-up, then the
mean of three runs (one for the consensus). Last, PSMNet's step again after one BM/W in
the same process (what a pipeline does; its C kernels' threads must leave torch's speed as
it was). Prints a markdown table.

    python benchmarks/steps.py
"""

from __future__ import annotations

from collections.abc import Callable

import torch

import revlight
from revlight.consensus import Consensus

from _common import apply_smoke, benchmark_parser, markdown_table, time_calls

#: The sizes of a measurement: (height, width) of the frames (MCN, consensus, eval), the
#: stereo training crops, the consensus's N, the networks' max disparity and the timed runs.
SIZES = {"frame": (128, 384), "crops": ((128, 384), (96, 320), (64, 192)), "n": 50,
         "max_disp": 64, "runs": 3}
SMOKE_SIZES = {"frame": (64, 128), "crops": ((64, 64), (64, 128), (64, 192)), "n": 2,
               "max_disp": 16, "runs": 1}


def seconds(fn: Callable[[], object], runs: int = 3) -> float:
    """Seconds per call of ``fn`` after one warm-up call (the mean of ``runs``)."""
    return time_calls(fn, runs)[0]


def train_step(net: torch.nn.Module, *inputs: torch.Tensor) -> Callable[[], None]:
    optimizer = torch.optim.Adam([p for p in net.parameters() if p.requires_grad], 1e-4)

    def step() -> None:
        optimizer.zero_grad()
        sum(o.abs().mean() for o in net(*inputs)).backward()
        optimizer.step()

    return step


def measure(size: dict) -> list[tuple[str, str, float]]:
    """Every row: (what, size, seconds), at ``size`` (:data:`SIZES` or :data:`SMOKE_SIZES`)."""
    torch.manual_seed(0)
    rows = []
    fh, fw = size["frame"]
    runs, max_disp = size["runs"], size["max_disp"]
    image = torch.rand(2, 3, fh, fw)
    sparse = torch.rand(2, 1, fh, fw) * (torch.rand(2, 1, fh, fw) < 0.1) * 30
    for width in (0.25, 0.5):
        net = revlight.build("completion", "monoresmatch", width=width).train()
        rows.append((f"MCN train step, width {width}", f"B2, {fh} x {fw}",
                     seconds(train_step(net, image, sparse), runs)))
        net.eval()
        consensus = Consensus(n=size["n"], batch=10)
        generator = torch.Generator().manual_seed(0)

        def distill() -> None:
            with torch.no_grad():
                consensus(net, image[:1], sparse[:1], generator)

        rows.append((f"distill N = {size['n']}, width {width}", f"one frame, {fh} x {fw}",
                     seconds(distill, 1)))
    for name in ("stereodepth", "psmnet"):
        net = revlight.build("backbone", name, max_disp=max_disp).train()
        for h, w in size["crops"]:
            pair = torch.rand(2, 3, h, w), torch.rand(2, 3, h, w)
            rows.append((f"{name} train step", f"B2, {h} x {w}",
                         seconds(train_step(net, *pair), runs)))
        net.eval()
        pair = torch.rand(1, 3, fh, fw), torch.rand(1, 3, fh, fw)

        def infer() -> None:
            with torch.no_grad():
                net(*pair)

        rows.append((f"{name} eval", f"one pair, {fh} x {fw}", seconds(infer, runs)))
    matcher = revlight.build("matcher", "bm", max_disp=max_disp)
    wild = revlight.build("filter", "wild")
    left, right = torch.rand(1, 3, fh, fw), torch.rand(1, 3, fh, fw)
    wild(matcher(left, right), left, right, matcher)
    net = revlight.build("backbone", "psmnet", max_disp=max_disp).train()
    h, w = size["crops"][-1]
    pair = torch.rand(2, 3, h, w), torch.rand(2, 3, h, w)
    rows.append(("psmnet train step, after one BM/W in the process", f"B2, {h} x {w}",
                 seconds(train_step(net, *pair), runs)))
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = benchmark_parser(__doc__, "every row at 64 x 128 (crops 64 x 64 to 64 x 192), N = 2, "
                                       "max disparity 16, one timed run")
    args = parser.parse_args(argv)
    rows = measure(SMOKE_SIZES if apply_smoke(args) else SIZES)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads\n")
    print(markdown_table(("what", "size", "seconds"),
                         [(what, size, f"{value:.2f}") for what, size, value in rows], "llr"))


if __name__ == "__main__":
    main()
