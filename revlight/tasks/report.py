"""``task=report sweep_dir=DIR``: one table and one plot of a Hydra multirun sweep.

A sweep (``python -m revlight -m ... consensus.gamma=1,3,5``) leaves one folder per job under
its sweep folder, each with Hydra's ``.hydra/overrides.yaml`` and, for tasks that measure,
``metrics.json``. The report finds the keys whose values differ between jobs (the swept
keys), and writes into ``DIR``:

- ``report.md`` (also printed): one row per job, its swept values and the Noc / All metrics;
- ``report.json``: the same rows, every metric;
- ``report.png``: ``task.metric`` (e.g. ``noc.d1``) against the swept key ``task.x`` (default:
  the first one), one line per combination of the other swept keys; numeric values on a
  numeric axis, others (``matcher=bm,sgm``) as categories in sweep order.

Jobs with no ``metrics.json`` (failed, still running, or a task that measures nothing) are
listed as such and left out of the plot.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from revlight.data import io
from revlight.data.io import DataError, atomic_write_text

#: The metrics the table shows per region (report.json keeps them all).
SHOWN = ("d1", "epe", "density")


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def read_jobs(sweep_dir: Path) -> list[dict[str, Any]]:
    """Every job folder of a sweep: ``{"job", "overrides": {key: value}, "metrics"}``."""
    if not sweep_dir.is_dir():
        raise DataError(sweep_dir, "no such sweep folder")
    jobs = []
    for overrides_file in sorted(sweep_dir.glob("*/.hydra/overrides.yaml")):
        folder = overrides_file.parent.parent
        overrides: dict[str, str] = {}
        for item in OmegaConf.load(overrides_file):
            key, _, value = str(item).partition("=")
            overrides[key.lstrip("+~")] = value
        metrics_file = folder / "metrics.json"
        try:
            metrics = json.loads(metrics_file.read_text()) if metrics_file.is_file() else None
        except json.JSONDecodeError as exc:
            raise DataError(metrics_file, f"is not valid JSON: {exc}") from exc
        jobs.append({"job": folder.name, "overrides": overrides, "metrics": metrics})
    if not jobs:
        raise DataError(sweep_dir, "holds no job folders with .hydra/overrides.yaml: is it the "
                                   "folder of a multirun (-m) sweep?")
    jobs.sort(key=lambda j: (_number(j["job"]) is None, _number(j["job"]) or 0, j["job"]))
    return jobs


def swept_keys(jobs: list[dict[str, Any]]) -> list[str]:
    """The override keys whose value is not the same in every job, in command-line order."""
    keys: list[str] = []
    for job in jobs:
        keys += [k for k in job["overrides"] if k not in keys]
    return [k for k in keys if len({j["overrides"].get(k) for j in jobs}) > 1]


def _lookup(metrics: dict[str, Any] | None, metric: str) -> float | None:
    region, _, name = metric.partition(".")
    value = (metrics or {}).get(region, {}).get(name)
    return float(value) if isinstance(value, (int, float)) else None


def format_report(jobs: list[dict[str, Any]], keys: list[str]) -> str:
    """The markdown table: job, swept values, Noc / All metrics."""
    regions = [r for r in ("noc", "all") if any(r in (j["metrics"] or {}) for j in jobs)]
    columns = [f"{r} {m}" for r in regions for m in SHOWN]
    lines = ["| job | " + " | ".join(keys + columns) + " |",
             "|:--|" + ":--|" * len(keys) + "--:|" * len(columns)]
    for job in jobs:
        values = [job["overrides"].get(k, "") for k in keys]
        if job["metrics"] is None:
            cells = ["no metrics.json"] + [""] * (len(columns) - 1) if columns else []
        else:
            cells = []
            for r in regions:
                for m in SHOWN:
                    v = _lookup(job["metrics"], f"{r}.{m}")
                    cells.append("" if v is None else f"{v:.3f}" if m == "epe" else f"{v:.2f}")
        lines.append(f"| {job['job']} | " + " | ".join(values + cells) + " |")
    return "\n".join(lines)


def plot_sweep(jobs: list[dict[str, Any]], keys: list[str], x: str, metric: str) -> Any:
    """The plot of ``metric`` against ``x``: one series per combination of the other keys."""
    from revlight.viz import line_plot

    raw = [j["overrides"].get(x, "") for j in jobs]
    numeric = all(_number(v) is not None for v in raw)
    categories = list(dict.fromkeys(raw))
    series: dict[str, list[tuple[float, float]]] = {}
    for job, value in zip(jobs, raw):
        y = _lookup(job["metrics"], metric)
        if y is None:
            continue
        name = ", ".join(f"{k}={job['overrides'].get(k, '')}" for k in keys if k != x) or metric
        pos = _number(value) if numeric else float(categories.index(value))
        series.setdefault(name, []).append((pos, y))
    if not series:
        raise DataError(Path(x), f"no job of the sweep has the metric {metric!r} in its "
                                 f"metrics.json (regions.metrics such as noc.d1)")
    labels = None if numeric else {float(i): c for i, c in enumerate(categories)}
    return line_plot(series, xlabel=x, ylabel=metric, title=f"{metric} against {x}",
                     xticklabels=labels)


def report(cfg: Any) -> dict[str, Any]:
    """The task: summarise the sweep of ``sweep_dir``; returns the rows and the files written."""
    if cfg.get("sweep_dir") is None:
        raise DataError(Path("."), "task=report needs sweep_dir=DIR (a multirun's sweep folder, "
                                   "e.g. multirun/pipeline/2026-01-01_12-00-00)")
    sweep_dir = Path(cfg.sweep_dir)
    jobs = read_jobs(sweep_dir)
    keys = swept_keys(jobs)
    table = format_report(jobs, keys)
    print(table)
    atomic_write_text(sweep_dir / "report.md", table + "\n")
    atomic_write_text(sweep_dir / "report.json",
                      json.dumps({"swept": keys, "jobs": jobs}, indent=2) + "\n")
    files = {"table": str(sweep_dir / "report.md")}
    x = cfg.task.x if cfg.task.get("x") is not None else (keys[0] if keys else None)
    if x is None:
        print("one configuration only (no swept key): no plot")
    else:
        if x not in keys:
            raise DataError(sweep_dir, f"task.x={x!r} is not a swept key of this sweep "
                                       f"(swept: {', '.join(keys) or 'none'})")
        io.write_image(sweep_dir / "report.png", plot_sweep(jobs, keys, x, str(cfg.task.metric)))
        files["plot"] = str(sweep_dir / "report.png")
        print(f"plot of {cfg.task.metric} against {x}: {files['plot']}")
    return {"swept": keys, "jobs": jobs, **files}
