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
  GFLOP/s;
- the two cores, three ways (each the mean of ``--runs`` steps after a warm-up, the MCN step
  at the README's sizes): ``MCN train step, one process`` (B2 on ``--threads`` threads, as
  ``task=train_mcn`` runs it, in a child process), ``MCN train step, two processes side by
  side`` (B1 in each of two child processes of one thread running at the same time, the
  slower one's time: what a data-parallel step over the two cores could at best take,
  before the gradients are exchanged), ``MCN train step, two Python threads`` (the batch
  split in two halves, each half's losses and gradients on a thread of its own with one
  torch thread, the gradients summed, one Adam step).

    python benchmarks/mcn_parts.py --threads 2
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

from _common import (SIZES, SMOKE_SIZES, answer_child, apply_smoke, benchmark_parser,
                     counted, frames, markdown_table, mcn_step, run_child,
                     run_children_at_once, set_threads, time_calls)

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


def step_child(batch: int, runs: int, threads: int, smoke: bool) -> float:
    """In a child process: the MCN's training step on ``batch`` crops, on ``threads`` torch
    threads, as the training runs (:func:`_common.set_threads`)."""
    set_threads(threads)
    return time_calls(mcn_step(dict(SMOKE_SIZES if smoke else SIZES), True,
                               batch_size=batch), runs)[0]


def threaded_step(size: dict) -> Callable[[], None]:
    """The MCN's step with the batch of 2 split over two Python threads of one torch thread
    each: each half's losses (halved) and gradients on its thread, their sum, one Adam step."""
    import concurrent.futures

    import torch

    from revlight.completion.module import MCNModule
    from revlight.optim import build_optimizer

    torch.manual_seed(0)
    module = MCNModule({"name": "monoresmatch", "width": size["width"]}, channels_last=True)
    module.layout()
    batch = frames(size, 2, torch.Generator().manual_seed(0), "mcn_crop")
    halves = [{key: value[i:i + 1] if torch.is_tensor(value) else value
               for key, value in batch.items()} for i in range(2)]
    params = [p for p in module.parameters() if p.requires_grad]
    optimizer = build_optimizer(params, None, 1e-4)
    pool = concurrent.futures.ThreadPoolExecutor(2, initializer=torch.set_num_threads,
                                                 initargs=(1,))

    def half(part: dict) -> tuple:
        return torch.autograd.grad(module.losses(part)["loss"] * 0.5, params,
                                   allow_unused=True)

    def step() -> None:
        optimizer.zero_grad()
        first, second = pool.map(half, halves)
        for p, a, b in zip(params, first, second):
            p.grad = b if a is None else a if b is None else a + b
        optimizer.step()

    return step


def core_rows(runs: int, threads: int, smoke: bool) -> list[tuple[str, str, float]]:
    size = dict(SMOKE_SIZES if smoke else SIZES)
    shape = f"{size['mcn_crop'][0]} x {size['mcn_crop'][1]}, width {size['width']}"
    job = {"kind": "step", "runs": runs, "smoke": smoke}
    one = run_child(__file__, [{**job, "batch": 2, "threads": threads}])[0]
    side = run_children_at_once(__file__, [{**job, "batch": 1, "threads": 1}] * 2)
    import torch

    before = torch.get_num_threads()
    threaded = time_calls(threaded_step(size), runs)[0]
    torch.set_num_threads(before)
    return [("MCN train step, one process", f"B2, {shape}, {threads} threads", one),
            ("MCN train step, two processes side by side",
             f"B1 each, {shape}, 1 thread each (the slower)", max(side)),
            ("MCN train step, two Python threads", f"B1 each, {shape}, 1 thread each", threaded)]


def child(kind: str = "concatenation", **job) -> float:
    """A child's measurement: ``step`` (:func:`step_child`) or a concatenation, with torch's
    threads only, malloc as the process starts with it unless ``keep`` (so not
    :func:`_common.set_threads`, which keeps freed memory)."""
    if kind == "step":
        return step_child(**job)
    import torch

    torch.set_num_threads(job["threads"])
    return concatenation_child(job["batch"], job["runs"], job["keep"])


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
    rows += core_rows(args.runs, args.threads, smoke)
    print(markdown_table(("what", "size", "ms"),
                         [(what, shape, f"{seconds * 1000:.1f}") for what, shape, seconds in rows],
                         "llr"))


if __name__ == "__main__":
    main()
