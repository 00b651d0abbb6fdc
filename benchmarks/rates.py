"""The rate (GFLOP/s) of the MCN's training step and of the consensus, against PSMNet's
training step in the same run: how close to what this CPU does the MCN's parts run.

FLOPs are counted with ``torch.utils.flop_counter`` (convolutions and matrix products, forward
and backward), once per row; seconds are the mean of ``--runs`` timed calls after one
warm-up, measured ``--rounds`` times with every row in turn (the median is printed: the
machine's speed drifts by 10-30% over minutes, and in turn each row meets the same drift).
Rows, at the main job's sizes (the synthetic data, ``data=synth``):

- ``PSMNet train step`` (the reference): B = 2, the stereo crop 64 x 192, max disparity 64,
  the sum of its outputs' mean absolute values as the loss, Adam as the trainings build it
  (``revlight.optim``: fused);
- ``MCN train step``: ``MCNModule.losses`` (berHu on both heads, reconstruction, smoothness)
  of a batch of 2 crops of 128 x 192 (the README's schedule, ``schedule.mcn_crop``) at width
  0.25, backward, Adam: what ``task=train_mcn`` runs a step, in the layout it trains in
  (``--layout``: channels-last weights on the CPU, ``task.channels_last``, or
  channels-first);
- ``MCN train step, channels-last, torch.compile`` (with ``--compile``): the same step with
  ``MCNModule.losses`` (the network and the losses) through ``torch.compile`` (revlight's
  native kernels step aside while it traces, so it compiles the torch code);
- ``MCN network alone``: the same network's forward and backward with a plain loss (the
  mean absolute values of its outputs): what its convolutions reach without the loss terms;
- ``consensus``: the N = 50 inferences of one view of one 128 x 384 frame, 10 at a time, as
  ``task=distill`` runs them (channels-last weights).

``x PSMNet``: the row's rate over the reference's. Prints a markdown table.

    python benchmarks/rates.py                      # 2 threads, both layouts
    python benchmarks/rates.py --threads 1
"""

from __future__ import annotations

import statistics
from collections.abc import Callable

import torch

import revlight
from revlight.consensus import Consensus
from revlight.optim import build_optimizer

from _common import (SIZES, SMOKE_SIZES, apply_smoke, benchmark_parser, counted, frames,
                     markdown_table, mcn_step, psmnet_step, set_threads, time_calls)

def mcn_network_step(size: dict) -> Callable[[], None]:
    """The MCN's network alone, channels-last: forward, the sum of its outputs' mean absolute
    values, backward, Adam (no berHu, reconstruction or smoothness terms)."""
    torch.manual_seed(0)
    net = revlight.build("completion", "monoresmatch", width=size["width"]).train()
    net = net.to(memory_format=torch.channels_last)
    batch = frames(size, 2, torch.Generator().manual_seed(0), "mcn_crop")
    optimizer = build_optimizer(net.parameters(), None, 1e-4)

    def step() -> None:
        optimizer.zero_grad()
        left, right = net.forward_with_right(batch["left"], batch["proxy"])
        sum(o.abs().mean() for o in [*left, *right]).backward()
        optimizer.step()

    return step


def consensus_view(size: dict) -> Callable[[], None]:
    net = revlight.build("completion", "monoresmatch", width=size["width"]).eval()
    net = net.to(memory_format=torch.channels_last)
    consensus = Consensus(n=size["n"], batch=size["batch"])
    frame = frames(size, 1, torch.Generator().manual_seed(1))

    def infer() -> None:
        with torch.no_grad():
            consensus(net, frame["left"], frame["proxy"], torch.Generator().manual_seed(0))

    return infer


def measure(size: dict, runs: int, layouts: list[str], rounds: int = 1,
            compiled: bool = False) -> list[tuple]:
    """Rows (what, size, GFLOP, seconds: the median over ``rounds``); the first is the
    reference."""
    h, w = size["frame"]
    mh, mw = size["mcn_crop"]
    ch, cw = size["crop"]
    jobs = [("PSMNet train step", f"B2, {ch} x {cw}", psmnet_step(size), runs)]
    for layout in layouts:
        jobs.append((f"MCN train step, {layout}", f"B2, {mh} x {mw}, width {size['width']}",
                     mcn_step(size, layout == "channels-last"), runs))
    if compiled:
        jobs.append(("MCN train step, channels-last, torch.compile",
                     f"B2, {mh} x {mw}, width {size['width']}",
                     mcn_step(size, True, compiled=True), runs))
    jobs.append(("MCN network alone, channels-last", f"B2, {mh} x {mw}, width {size['width']}",
                 mcn_network_step(size), runs))
    jobs.append((f"consensus, N = {size['n']}", f"one view, {h} x {w}, batch {size['batch']}",
                 consensus_view(size), 1))
    # the compiled step's work is the eager step's (the counter sees no compiled kernels)
    flops = [counted(fn) if "torch.compile" not in what else None
             for what, _, fn, _ in jobs]
    flops = [f if f is not None else flops[1] for f in flops]
    seconds: list[list[float]] = [[] for _ in jobs]
    for r in range(rounds):  # every row once a round, so that a slow spell hits them all
        for (what, _, fn, count), gflop, times in zip(jobs, flops, seconds):
            times.append(time_calls(fn, count)[0])
            print(f"[round {r + 1}: {what}: {gflop:.2f} GFLOP in {times[-1]:.3f} s]",
                  flush=True)
    if rounds > 1:  # each row's rate over the reference's, round by round
        print("\nx PSMNet, round by round:")
        for (what, _, _, _), gflop, times in zip(jobs[1:], flops[1:], seconds[1:]):
            ratios = [(gflop / t) / (flops[0] / ref) for t, ref in zip(times, seconds[0])]
            print(f"- {what}: " + ", ".join(f"{r:.2f}" for r in ratios))
    return [(what, shape, gflop, statistics.median(times))
            for (what, shape, _, _), gflop, times in zip(jobs, flops, seconds)]


def main(argv: list[str] | None = None) -> None:
    parser = benchmark_parser(__doc__, "frames 64 x 128, crop 64 x 64, N = 2, one timed run")
    parser.add_argument("--threads", type=int, default=2, help="torch's intra-op threads")
    parser.add_argument("--runs", type=int, default=5, help="timed calls of a training step")
    parser.add_argument("--rounds", type=int, default=3,
                        help="times every row is measured, in turn; the table gives medians")
    parser.add_argument("--layout", choices=("both", "channels-last", "channels-first"),
                        default="both", help="the MCN training step's layout(s)")
    parser.add_argument("--compile", action="store_true",
                        help="a row of the MCN step through torch.compile (minutes to compile)")
    args = parser.parse_args(argv)
    smoke = apply_smoke(args, runs=1)
    set_threads(args.threads)
    layouts = ["channels-last", "channels-first"] if args.layout == "both" else [args.layout]
    rows = measure(SMOKE_SIZES if smoke else SIZES, args.runs, layouts,
                   1 if smoke else args.rounds, args.compile)
    reference = rows[0][2] / rows[0][3]
    print(f"\ntorch {torch.__version__}, {torch.get_num_threads()} threads\n")
    print(markdown_table(
        ("what", "size", "GFLOP", "seconds", "GFLOP/s", "x PSMNet"),
        [(what, shape, f"{gflop:.2f}", f"{seconds:.3f}", f"{gflop / seconds:.1f}",
          f"{gflop / seconds / reference:.2f}") for what, shape, gflop, seconds in rows],
        "llrrrr"))


if __name__ == "__main__":
    main()
