"""The README's Run beside the same network and schedule on the two traditional supervisions.

Runs the pipelines of ``+experiment=<backbone>_mcn_bmw`` (the README's Run with
``--backbone psmnet``: the consensus of the MCN trained on BM/W proxies), ``<backbone>_bmw``
and ``<backbone>_sgml`` (the BM/W and SGM/L proxies themselves) with one stage cache, so the
BM/W proxies are computed once, on the schedule the dataset config picks
(``conf/schedule/synth.yaml`` on the synthetic data) with any ``--option``. Prints one table:
per supervision, the labels the network learnt from, scored on the training frames they
label (density, Noc D1: the proxy protocol), and the network's D1 All, D1 Noc and EPE Noc on
the testing split (the network protocol); then whether the consensus is denser than BM/W and
less wrong than SGM/L, and whether its network beats the other two. Everything is written
under ``--out`` (one folder per experiment, ``stages/`` the shared cache); reruns reuse every
finished stage.

    python benchmarks/supervision.py --out outputs/supervision
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from _common import apply_smoke, benchmark_parser, markdown_table, run_task, smoke_data

#: Row -> (the experiment's recipe suffix, the stage whose output the network learnt from).
ROWS = {
    "MCN-BM/W-ARC": ("mcn_bmw", "distill"),
    "BM/W": ("bmw", "proxies"),
    "SGM/L": ("sgml", "proxies"),
}


def labels_and_network(result: dict, learnt_from: str) -> tuple[dict, dict, float]:
    """The learnt-from stage's metrics, the network's, and the run's seconds (its stages'
    ``seconds``, reused ones included)."""
    stages = {name: json.loads((Path(folder) / "stage.json").read_text())
              for name, folder in result["stages"].items()}
    seconds = sum(float(stage.get("seconds", 0.0)) for stage in stages.values())
    return stages[learnt_from]["result"], result["metrics"], seconds


def main(argv: list[str] | None = None) -> None:
    parser = benchmark_parser(__doc__, "the three pipelines with debug=tiny on 2 toy frames")
    parser.add_argument("--backbone", default="psmnet")
    parser.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                        help="an override of every pipeline, e.g. schedule.stereo_steps=500 "
                             "(repeatable)")
    parser.add_argument("--out", default="outputs/supervision")
    args = parser.parse_args(argv)
    options = list(args.option)
    if apply_smoke(args):
        options = [*options, *smoke_data(args.smoke), "trainer.accelerator=cpu"]
        args.out = str(args.smoke / "supervision")
    out = Path(args.out)
    rows: dict[str, dict] = {}
    for name, (recipe, learnt_from) in ROWS.items():
        experiment = f"{args.backbone}_{recipe}"
        start = time.perf_counter()
        result = run_task([f"+experiment={experiment}", *options, f"output_dir={out / experiment}",
                           f"task.cache_dir={out / 'stages'}"])
        labels, network, seconds = labels_and_network(result, learnt_from)
        rows[name] = {"experiment": experiment, "labels": labels, "network": network,
                      "seconds": round(seconds, 1)}
        print(f"[{experiment}: {time.perf_counter() - start:.0f} s here, its stages "
              f"{seconds:.0f} s]", flush=True)

    print(f"\n{args.backbone} on each supervision, the schedule of the dataset config"
          + (f" with {' '.join(args.option)}" if args.option else "")
          + "; labels scored on the training frames they label (proxy protocol), the network "
            "on the testing split (network protocol)\n")
    cells = [(name, row["experiment"], f"{row['labels']['noc']['density']:.2f}",
              f"{row['labels']['noc']['d1']:.2f}", f"{row['network']['all']['d1']:.2f}",
              f"{row['network']['noc']['d1']:.2f}", f"{row['network']['noc']['epe']:.2f}",
              f"{row['seconds']:.0f}") for name, row in rows.items()]
    print(markdown_table(("supervision", "experiment", "labels density Noc (%)",
                          "labels D1 Noc (%)", "network D1 All (%)", "network D1 Noc (%)",
                          "network EPE Noc (px)", "stages (s)"), cells, "llrrrrrr"))
    mcn, bmw, sgml = (rows[name] for name in ROWS)
    checks = {
        "the consensus is denser than BM/W": mcn["labels"]["noc"]["density"] > bmw["labels"]["noc"]["density"],
        "the consensus's D1 is below SGM/L's": mcn["labels"]["noc"]["d1"] < sgml["labels"]["noc"]["d1"],
        "its network beats BM/W's (D1 All)": mcn["network"]["all"]["d1"] < bmw["network"]["all"]["d1"],
        "its network beats SGM/L's (D1 All)": mcn["network"]["all"]["d1"] < sgml["network"]["all"]["d1"],
    }
    print()
    for what, holds in checks.items():
        print(f"- {what}: {'yes' if holds else 'no'}")
    out.mkdir(parents=True, exist_ok=True)
    (out / "supervision.json").write_text(json.dumps({"rows": rows, "checks": checks}, indent=2) + "\n")


if __name__ == "__main__":
    main()
