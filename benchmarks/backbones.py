"""Time the deep stereo backbones: parameters, inference, one training step, peak memory.

For each backbone, two measurements, each in its own process so that its peak memory is
its own:

- eval: one B=1 pair at 384 x 1280 (KITTI's padded size), ``torch.no_grad``, eval mode;
- train: one step at 192 x 640 with batch 2 (the paper's crops): forward in training mode,
  the authors' loss (mean over outputs of w_i * smooth L1 on the valid pixels of a random
  proxy), backward, and an Adam step (lr 1e-4).

Each is run once to warm up, then timed (the mean of ``--repeats`` runs). Memory is the growth
of the process's peak resident set (``ru_maxrss``) over its value once the network is built
and the inputs made, or of ``torch.cuda.max_memory_allocated`` on CUDA.

    python benchmarks/backbones.py                                  # all five, on the CPU
    python benchmarks/backbones.py --backbones stereodepth iresnet --device cuda
"""

from __future__ import annotations

import sys

from _common import (BACKBONES, answer_child, apply_smoke, benchmark_parser, markdown_table,
                     measure_backbone, run_children)

def main(argv: list[str] | None = None) -> None:
    parser = benchmark_parser(__doc__, "every backbone, eval at 64 x 128, train at 64 x 64, "
                                       "max disparity 16, in one child process", children=True)
    parser.add_argument("--backbones", nargs="+", default=list(BACKBONES), choices=BACKBONES)
    parser.add_argument("--device", default="cpu", help="cpu, cuda, cuda:1, ...")
    parser.add_argument("--eval-size", nargs=2, type=int, default=(384, 1280),
                        metavar=("H", "W"))
    parser.add_argument("--train-size", nargs=2, type=int, default=(192, 640),
                        metavar=("H", "W"))
    parser.add_argument("--batch", type=int, default=2, help="training batch size")
    parser.add_argument("--max-disp", type=int, default=192)
    parser.add_argument("--repeats", type=int, default=1, help="timed runs after the warm-up")
    args = parser.parse_args(argv)
    if args.child:
        answer_child(args.child, measure_backbone)
        return
    smoke = apply_smoke(args, eval_size=(64, 128), train_size=(64, 64), max_disp=16, repeats=1)

    import torch

    print(f"torch {torch.__version__}, device {args.device}, threads {torch.get_num_threads()}")
    print()
    eh, ew = args.eval_size
    th, tw = args.train_size
    memory = "peak CUDA memory" if args.device.startswith("cuda") else "peak RSS growth"
    columns = ("backbone", "parameters (M)", f"eval {eh} x {ew}, B=1 (s)", f"{memory}, eval (MB)",
               f"train step {th} x {tw}, B={args.batch} (s)", f"{memory}, train (MB)")
    jobs = [{"name": name, "mode": mode, "device": args.device,
             "size": list(args.eval_size if mode == "eval" else args.train_size),
             "batch": 1 if mode == "eval" else args.batch, "max_disp": args.max_disp,
             "repeats": args.repeats}
            for name in args.backbones for mode in ("eval", "train")]
    results = run_children(__file__, jobs, together=smoke)
    rows = []
    for name in args.backbones:
        e, t = next(results), next(results)
        rows.append((name, f"{e['params'] / 1e6:.2f}", f"{e['seconds']:.2f}",
                     f"{e['memory_mb']:.0f}", f"{t['seconds']:.2f}", f"{t['memory_mb']:.0f}"))
        print(f"{name}: eval {e['seconds']:.2f} s, train {t['seconds']:.2f} s", file=sys.stderr,
              flush=True)
    print(markdown_table(columns, rows, "lrrrrr"))


if __name__ == "__main__":
    main()
