"""Time revlight's RAFT-Stereo beside the official code (princeton-vl/RAFT-Stereo), by turns.

Both networks hold the same random weights (the official module names are revlight's) and
read the same pair: the official one x 255, as its code takes images. Two measurements:

- eval: one B=1 pair, ``iters`` updates (32, the official evaluation), ``torch.no_grad``,
  eval mode (the official ``test_mode=True``: only the last update upsampled);
- train: one step of batch ``--batch``, ``train_iters`` updates (22, the README's training),
  BatchNorm frozen (the official ``freeze_bn``), the sequence loss over every update
  (revlight's :class:`revlight.losses.SequenceLoss` on both, the official flows negated),
  backward and an AdamW step.

The two codes run in turn, ``--runs`` times each after one warm-up each, in one process on
``--threads`` threads (1 by default: a single thread is disturbed least by other work on the
machine); each cell is the mean of the runs. Without ``--official`` revlight's column alone.

    python benchmarks/raft_official.py --official path/to/RAFT-Stereo --runs 2
"""

from __future__ import annotations

import importlib
import sys
import time
import types
from pathlib import Path

from _common import apply_smoke, benchmark_parser, markdown_table, set_threads


def official_network(folder: Path, arguments: dict) -> object:
    """The official ``RAFTStereo`` of a checkout at ``folder``, built with its argparse
    defaults (``demo.py``'s) updated by ``arguments``."""
    sys.path.insert(0, str(folder))
    module = importlib.import_module("core.raft_stereo")
    args = types.SimpleNamespace(
        hidden_dims=[128] * 3, corr_implementation="reg", shared_backbone=False,
        corr_levels=4, corr_radius=4, n_downsample=2, context_norm="batch",
        slow_fast_gru=False, n_gru_layers=3, mixed_precision=False, **arguments)
    return module.RAFTStereo(args)


def main(argv: list[str] | None = None) -> None:
    parser = benchmark_parser(__doc__, "revlight's network alone (and the official one with "
                                       "--official) at 64 x 128, 2 updates, one run")
    parser.add_argument("--official", type=Path, default=None,
                        help="a checkout of princeton-vl/RAFT-Stereo (6068c1a)")
    parser.add_argument("--eval-size", nargs=2, type=int, default=(384, 1280), metavar=("H", "W"))
    parser.add_argument("--train-size", nargs=2, type=int, default=(192, 640), metavar=("H", "W"))
    parser.add_argument("--batch", type=int, default=2, help="training batch size")
    parser.add_argument("--iters", type=int, default=32, help="eval updates")
    parser.add_argument("--train-iters", type=int, default=22, help="training updates")
    parser.add_argument("--runs", type=int, default=2, help="timed runs of each, by turns")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args(argv)
    apply_smoke(args, eval_size=(64, 128), train_size=(64, 128), iters=2, train_iters=2, runs=1)
    set_threads(args.threads)

    import torch

    import revlight
    from revlight.losses import SequenceLoss

    torch.manual_seed(0)
    ours = revlight.build("backbone", "raftstereo", iters=args.iters, train_iters=args.train_iters)
    nets = {"revlight": ours}
    if args.official is not None:
        theirs = official_network(args.official, {})
        theirs.load_state_dict(ours.state_dict())  # the same names, the same weights
        nets["official"] = theirs

    def forward(name, net, left, right, iters, train):
        if name == "revlight":
            return net(left, right)  # train_iters / iters are the network's own
        flows = net(255 * left, 255 * right, iters=iters, test_mode=not train)
        return [-f[:, :1] for f in flows] if train else [-flows[1][:, :1]]

    def eval_run(name, net, pair):
        net.eval()
        with torch.no_grad():
            return forward(name, net, *pair, args.iters, False)[-1]

    def train_run(name, net, pair, target, optimizer, loss):
        net.train()
        if name == "official":
            net.freeze_bn()  # as its train_stereo.py does after train()
        outputs = forward(name, net, *pair, args.train_iters, True)
        value = loss(outputs, target)
        optimizer.zero_grad(set_to_none=True)
        value.backward()
        optimizer.step()

    generator = torch.Generator().manual_seed(1)
    eh, ew = args.eval_size
    th, tw = args.train_size
    eval_pair = [torch.rand(1, 3, eh, ew, generator=generator) for _ in "lr"]
    train_pair = [torch.rand(args.batch, 3, th, tw, generator=generator) for _ in "lr"]
    target = torch.rand(args.batch, 1, th, tw, generator=generator) * 32
    loss = SequenceLoss(ours.loss_weights)
    optimizers = {name: torch.optim.AdamW(net.parameters(), lr=2e-4, weight_decay=1e-5, eps=1e-8)
                  for name, net in nets.items()}

    seconds: dict[tuple[str, str], list[float]] = {}
    differences = []
    for mode in ("eval", "train"):
        for repeat in range(args.runs + 1):  # the first of each: the warm-up
            maps = {}
            for name, net in nets.items():
                start = time.perf_counter()
                if mode == "eval":
                    maps[name] = eval_run(name, net, eval_pair)
                else:
                    train_run(name, net, train_pair, target, optimizers[name], loss)
                if repeat:
                    seconds.setdefault((mode, name), []).append(time.perf_counter() - start)
            if mode == "eval" and len(maps) == 2 and not repeat:
                differences.append(float((maps["revlight"] - maps["official"]).abs().max()))
        print(f"{mode}: " + ", ".join(f"{n} {[round(s, 2) for s in seconds[(mode, n)]]}"
                                      for n in nets), file=sys.stderr, flush=True)

    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread(s); mean of "
          f"{args.runs} run(s) each, by turns, after a warm-up each")
    if differences:
        print(f"eval outputs, max |revlight - official|: {differences[0]:.2e} px")
    print()

    def cell(mode, name):
        runs = seconds.get((mode, name))
        return f"{sum(runs) / len(runs):.2f}" if runs else "-"

    rows = [(f"eval {eh} x {ew}, B=1, {args.iters} updates", cell("eval", "revlight"),
             cell("eval", "official")),
            (f"train step {th} x {tw}, B={args.batch}, {args.train_iters} updates",
             cell("train", "revlight"), cell("train", "official"))]
    print(markdown_table(("RAFT-Stereo", "revlight (s)", "official code (s)"), rows, "lrr"))


if __name__ == "__main__":
    main()
