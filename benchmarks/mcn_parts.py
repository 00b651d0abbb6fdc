"""Where the MCN's training step and inference spend their time: the parts ``rates.py``
sums up.

Rows (each the median of ``--runs`` calls after a warm-up):

- ``correlation, torch`` / ``correlation, native``: the refinement's +-20 px correlation of
  B x 16 x 64 x 192 channels-last features (the consensus's batch of 10 at 128 x 384),
  forward and backward, by the torch code and by ``revlight.native``'s kernels;
- ``concatenation, fresh memory`` / ``concatenation, kept memory``: ``torch.cat`` of
  channels-last 8 + 2 + 8 channels at 8 x 128 x 384 (the refinement's largest, 28 MB, at a
  batch of 8: glibc keeps no block above 32 MiB, so at the consensus's batch of 10 this one
  is mapped fresh either way), with glibc's default malloc (each result in freshly mapped
  pages) and with freed memory kept (``revlight.native.keep_freed_memory``), each in a child
  process of its own;
- ``MCN train step: convolutions`` / ``MCN train step: the rest``: ``torch.profiler``'s self
  CPU time of the convolutions (forward and backward) in one training step at the README's
  sizes (B2, 128 x 192 crops, width 0.25), and of everything else, with the convolutions'
  GFLOP/s.

    python benchmarks/mcn_parts.py --threads 2
"""

from __future__ import annotations

import statistics
import time

from _common import (SIZES, SMOKE_SIZES, answer_child, apply_smoke, benchmark_parser,
                     counted, markdown_table, mcn_step, run_child, set_threads)

CONVOLUTIONS = ("aten::mkldnn_convolution", "aten::convolution_backward", "aten::_convolution",
                "aten::convolution")


def median_seconds(fn, runs: int) -> float:
    fn()
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def correlation_rows(batch: int, runs: int) -> list[tuple[str, str, float]]:
    import torch

    from revlight.completion.monoresmatch import correlation_1d

    g = torch.Generator().manual_seed(0)
    left, right = (torch.randn(batch, 16, 64, 192, generator=g).contiguous(
        memory_format=torch.channels_last).requires_grad_() for _ in range(2))
    rows = []
    for native in (False, True):
        def step() -> None:
            correlation_1d(left, right, 20, native=native).sum().backward()

        rows.append((f"correlation, {'native' if native else 'torch'}",
                     f"B{batch}, 16 x 64 x 192, forward + backward",
                     median_seconds(step, runs)))
    return rows


def concatenation_child(batch: int, runs: int, keep: bool) -> float:
    """In a child process: the concatenation's seconds, with freed memory kept or not."""
    import torch

    from revlight import native

    if keep:
        native.keep_freed_memory()
    parts = [torch.rand(batch, c, 128, 384).contiguous(memory_format=torch.channels_last)
             for c in (8, 2, 8)]
    return median_seconds(lambda: torch.cat(parts, 1), runs)


def step_rows(runs: int, smoke: bool) -> list[tuple[str, str, float]]:
    from torch.profiler import ProfilerActivity, profile


    size = dict(SMOKE_SIZES if smoke else SIZES)
    step = mcn_step(size, True)
    gflop = counted(step)
    for _ in range(2):
        step()
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(runs):
            step()
    events = prof.key_averages()
    total = sum(e.self_cpu_time_total for e in events) / runs / 1e6
    conv = sum(e.self_cpu_time_total for e in events if e.key in CONVOLUTIONS) / runs / 1e6
    shape = f"B2, {size['mcn_crop'][0]} x {size['mcn_crop'][1]}, width {size['width']}"
    return [("MCN train step: convolutions", f"{shape}; {gflop / conv:.0f} GFLOP/s", conv),
            ("MCN train step: the rest", shape, total - conv)]


def child(batch: int, runs: int, keep: bool, threads: int) -> float:
    """A concatenation child: torch's threads only, malloc as the process starts with it
    unless ``keep`` (so not :func:`_common.set_threads`, which keeps freed memory)."""
    import torch

    torch.set_num_threads(threads)
    return concatenation_child(batch, runs, keep)


def main(argv: list[str] | None = None) -> None:
    parser = benchmark_parser(__doc__, "B2 instead of B10, one run each, the MCN step at 64 x 64",
                              children=True)
    parser.add_argument("--threads", type=int, default=2, help="torch's intra-op threads")
    parser.add_argument("--runs", type=int, default=5, help="timed calls of each row")
    args = parser.parse_args(argv)
    if args.child:
        answer_child(args.child, child)
        return
    smoke = apply_smoke(args, runs=1)
    batch = 2 if smoke else 10
    set_threads(args.threads)
    rows = correlation_rows(batch, args.runs)
    for keep in (False, True):  # each in a fresh process: malloc's state is the process's
        cat_batch = min(batch, 8)
        seconds = run_child(__file__, [{"batch": cat_batch, "runs": args.runs, "keep": keep,
                                        "threads": args.threads}])[0]
        rows.append((f"concatenation, {'kept' if keep else 'fresh'} memory",
                     f"B{cat_batch}, 8 + 2 + 8 x 128 x 384, channels-last", seconds))
    rows += step_rows(args.runs, smoke)
    print(markdown_table(("what", "size", "ms"),
                         [(what, shape, f"{seconds * 1000:.1f}") for what, shape, seconds in rows],
                         "llr"))


if __name__ == "__main__":
    main()
