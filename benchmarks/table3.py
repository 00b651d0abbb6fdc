"""The embedded-data analogue of the paper's Table 3: one stereo network, four supervisions.

Trains ``--backbone`` through ``task=train_stereo`` on the first ``--frames`` frames of the
synthetic training split from each supervision: PHOTO (image reconstruction, no proxies),
BM/W and SGM/L proxies and the MCN-BM/W-ARC consensus, the proxy folders that
``benchmarks/table1.py`` wrote under ``--table1`` (run it first, with the same ``--frames``),
then scores each network on the testing split (``task=evaluate``). As the authors' stereo
training, each pair is flipped and swapped with probability ``--flip-p`` (0.5): the mirrored
right image becomes the reference, supervised by the right-view labels table1.py writes beside
the left ones (``proxies_right/``, ``consensus_right/``; PHOTO needs none). Prints one row per
supervision: the training proxies against the ground truth (density, Noc D1) and the
network's error on the testing split. Everything is written under ``--out``; reruns resume.

    python benchmarks/table1.py --frames 60 --steps 2000 --p 0.05 --lr 1e-3 --net-width 0.25 \\
        --rows plain,r,arc --out outputs/table1_long
    python benchmarks/table3.py --table1 outputs/table1_long --steps 1000
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

from _common import apply_smoke, benchmark_parser, markdown_table, smoke_data

#: Supervision name -> (folder under --table1 holding its proxies and metrics.json, or None).
SOURCES = {
    "PHOTO": None,
    "BM/W": ("bmw", "proxies"),
    "SGM/L": ("sgml", "proxies"),
    "MCN-BM/W-ARC": ("distill_arc", "consensus"),
    "MCN-SGM/L-ARC": ("distill_sgml_arc", "consensus"),
}


def main(argv: list[str] | None = None) -> None:
    import revlight
    from revlight.app import run

    parser = benchmark_parser(__doc__, "benchmarks/table1.py --smoke DIR --rows arc,sgml_arc "
                                       "first, then every supervision 1 step on 64 x 128 crops "
                                       "of 2 toy frames")
    parser.add_argument("--table1", default="outputs/table1", help="benchmarks/table1.py's --out")
    parser.add_argument("--frames", type=int, default=60, help="training frames used")
    parser.add_argument("--backbone", default="stereodepth")
    parser.add_argument("--steps", type=int, default=1000, help="stereo training steps")
    parser.add_argument("--crop", default="64,192", help="training crop height,width")
    parser.add_argument("--lr", type=float, default=1e-4)
    parser.add_argument("--rows", default=",".join(list(SOURCES)[:4]),
                        help=f"supervisions to train, of {', '.join(SOURCES)}")
    parser.add_argument("--data-option", action="append", default=[], metavar="KEY=VALUE",
                        help="a data override for training and testing, e.g. data.textures=rich "
                             "(repeatable; give benchmarks/table1.py the same)")
    parser.add_argument("--train-option", action="append", default=[], metavar="KEY=VALUE",
                        help="an override of every stereo training, e.g. backbone.init_disp=6 "
                             "(repeatable)")
    parser.add_argument("--backbone-option", action="append", default=[], metavar="KEY=VALUE",
                        help="an override of the network, in training and testing, e.g. "
                             "backbone.iters=7 (repeatable)")
    parser.add_argument("--proxy-loss", default="default",
                        help="loss group option of the proxy rows (PHOTO's is photo; default: "
                             "the network's own, RAFT-Stereo's sequence loss, else proxy)")
    parser.add_argument("--flip-p", type=float, default=0.5,
                        help="flip-and-swap probability (the authors' 0.5; 0: the pairs as they are)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the trainings")
    parser.add_argument("--out", default="outputs/table3")
    args = parser.parse_args(argv)
    if apply_smoke(args, frames=1, steps=1, crop="64,128", rows=",".join(SOURCES)):
        subprocess.run([sys.executable, str(Path(__file__).with_name("table1.py")), "--smoke",
                        str(args.smoke), "--rows", "arc,sgml_arc"], check=True)  # into DIR/table1
        args.data_option = [*args.data_option, *smoke_data(args.smoke)]
        args.table1, args.out = str(args.smoke / "table1"), str(args.smoke / "table3")
    table1, out = Path(args.table1), Path(args.out)
    crop = [int(c) for c in args.crop.split(",")]
    rows: dict[str, dict] = {}
    for name in args.rows.split(","):
        if name not in SOURCES:
            raise SystemExit(f"unknown row {name!r}; known: {', '.join(SOURCES)}")
        source = SOURCES[name]
        tag = name.lower().replace("/", "").replace("-", "_")
        supervision = ["loss=photo"]
        train_metrics = None
        if source is not None:
            folder = table1 / source[0]
            if not (folder / source[1]).is_dir() or not (folder / "metrics.json").is_file():
                raise SystemExit(f"{folder / source[1]}: not found; run benchmarks/table1.py "
                                 f"--out {table1} first")
            supervision = [f"proxies={folder / source[1]}", f"loss={args.proxy_loss}"]
            right = folder / f"{source[1]}_right"
            if args.flip_p > 0:
                if not right.is_dir():
                    raise SystemExit(f"{right}: not found, and flip-and-swap needs it; run "
                                     f"benchmarks/table1.py --out {table1} again (it writes the "
                                     "right view), or give --flip-p 0")
                supervision.append(f"task.proxies_right={right}")
            train_metrics = json.loads((folder / "metrics.json").read_text())
        start = time.perf_counter()
        run(revlight.compose([
            "task=train_stereo", f"backbone={args.backbone}", *args.backbone_option, *supervision,
            f"data.limit={args.frames}", "data.split=training", *args.data_option, "logger=none",
            f"trainer.max_steps={args.steps}", "trainer.max_epochs=-1", f"task.crop=[{crop[0]},{crop[1]}]",
            f"task.lr={args.lr}", "task.lr_milestones=[1000000]", f"task.flip_p={args.flip_p}",
            f"seed={args.seed}", *args.train_option,
            f"output_dir={out / tag}"]))
        seconds = time.perf_counter() - start
        test = run(revlight.compose([
            "task=evaluate", f"backbone={args.backbone}", *args.backbone_option, "data.split=testing",
            *args.data_option,
            f"ckpt={out / tag / 'checkpoints' / 'last.ckpt'}", f"output_dir={out / (tag + '_test')}"]))
        rows[name] = {"train_proxies": train_metrics, "test": test, "seconds": round(seconds, 1)}
        print(f"[{name}: trained in {seconds:.0f} s]", flush=True)

    print(f"\n{args.backbone}, {args.steps} steps on {crop[0]} x {crop[1]} crops of {args.frames} "
          f"synthetic training frames, flip-and-swap p {args.flip_p:g}, seed {args.seed}; "
          "scored on the testing split\n")
    cells = []
    for name, row in rows.items():
        proxy = row["train_proxies"]
        density = f"{proxy['noc']['density']:.2f}" if proxy else "-"
        d1 = f"{proxy['noc']['d1']:.2f}" if proxy else "-"
        test = row["test"]
        if test["noc"]["density"] < 1.0:  # the network outputs 0 (under 1/256 px) nearly everywhere
            cells.append((name, density, d1,
                          f"collapsed (test density {test['noc']['density']:.2f}%)", "-", "-",
                          f"{row['seconds']:.0f}"))
            continue
        cells.append((name, density, d1, f"{test['noc']['d1']:.2f}", f"{test['noc']['epe']:.2f}",
                      f"{test['all']['d1']:.2f}", f"{row['seconds']:.0f}"))
    print(markdown_table(("supervision", "proxy density Noc", "proxy D1 Noc", "test D1 Noc",
                          "test EPE Noc", "test D1 All", "train seconds"), cells, "lrrrrrr"))
    out.mkdir(parents=True, exist_ok=True)
    (out / "table3.json").write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
