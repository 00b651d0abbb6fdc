"""``task=report sweep_dir=DIR``: one table and one plot of a Hydra multirun sweep.

A sweep (``python -m revlight -m ... consensus.gamma=1,3,5``) leaves one folder per job under
its sweep folder, each with Hydra's ``.hydra/overrides.yaml`` and, for tasks that measure,
``metrics.json``. The report finds the keys whose values differ between jobs (the swept
keys), and writes into ``DIR``:

- ``report.md`` (also printed): one row per job, its swept values and the Noc / All metrics;
- ``report.json``: the same rows, every metric;
- ``report.png`` and ``report.svg`` (matplotlib, ``pip install 'revlight[plot]'``; without
  it the report says so and writes the table alone): one panel per metric of ``task.metric``
  (``noc.d1`` or a list, ``[noc.d1,noc.epe,noc.density]``) against the swept key ``task.x``
  (default: the first one), each axis with its unit, one series per combination of the other
  swept keys: lines over a numeric key, grouped bars over a categorical one (``matcher=bm,sgm``,
  in sweep order); for a sweep of sparse labels (proxies, consensus), a last panel of D1
  against density, Table 1's trade-off.

With ``task.frame=<id>``, ``report_<id>.png``: that frame's map of every job (its
predictions, consensus or proxies) beside its error, labelled with the job's swept values,
with the legends.

Jobs with no ``metrics.json`` (failed, still running, or a task that measures nothing) are
listed as such in the table and marked on the plot where they would be.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from revlight.data import io
from revlight.data.io import DataError, atomic_write_text
from revlight.tables import markdown_table


def _load_yaml(path: Path) -> Any:
    """A job's Hydra record (``.hydra/*.yaml``), or one line naming the file."""
    try:
        return OmegaConf.load(path)
    except Exception as exc:  # yaml's errors (a tag it cannot construct, bad syntax) and OmegaConf's
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DataError(path, f"cannot be read as a job's Hydra record ({first})") from None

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
        for item in _load_yaml(overrides_file):
            key, _, value = str(item).partition("=")
            overrides[key.lstrip("+~")] = value
        metrics_file = folder / "metrics.json"
        metrics = io.read_json(metrics_file, "a job's metrics.json") \
            if metrics_file.is_file() else None
        jobs.append({"job": folder.name, "overrides": overrides, "metrics": metrics})
    if not jobs:
        raise DataError(sweep_dir, "holds no job folders with .hydra/overrides.yaml: is it the "
                                   "folder of a multirun (-m) sweep?")
    jobs.sort(key=lambda j: (_number(j["job"]) is None, _number(j["job"]) or 0, j["job"]))
    return jobs


def job_label(job: dict[str, Any], keys: list[str]) -> str:
    """A job's values of ``keys``: ``matcher=bm, filter.top=0.4`` (empty without keys)."""
    return ", ".join(f"{k}={job['overrides'].get(k, '')}" for k in keys)


def swept_keys(jobs: list[dict[str, Any]]) -> list[str]:
    """The override keys whose value is not the same in every job, in command-line order."""
    keys: list[str] = []
    for job in jobs:
        keys += [k for k in job["overrides"] if k not in keys]
    return [k for k in keys if len({j["overrides"].get(k) for j in jobs}) > 1]


def _lookup(metrics: dict[str, Any] | None, metric: str) -> float | None:
    region, _, name = metric.partition(".")
    values = (metrics or {}).get(region)
    value = values.get(name) if isinstance(values, dict) else None  # not "protocol"
    return float(value) if isinstance(value, (int, float)) else None


def format_report(jobs: list[dict[str, Any]], keys: list[str],
                  shown: tuple[str, ...] = SHOWN) -> str:
    """The markdown table: job, swept values, Noc / All metrics (``shown``)."""
    from revlight.metrics import format_value

    regions = [r for r in ("noc", "all") if any(r in (j["metrics"] or {}) for j in jobs)]
    columns = [f"{r} {m}" for r in regions for m in shown]
    rows = []
    for job in jobs:
        values = [job["overrides"].get(k, "") for k in keys]
        if job["metrics"] is None:
            cells = ["no metrics.json"] + [""] * (len(columns) - 1) if columns else []
        else:
            cells = []
            for r in regions:
                for m in shown:
                    v = _lookup(job["metrics"], f"{r}.{m}")
                    cells.append("" if v is None else format_value(m, v))
        rows.append([job["job"], *values, *cells])
    return markdown_table(["job", *keys, *columns], rows, "l" * (1 + len(keys)) + "r" * len(columns))


def sweep_series(jobs: list[dict[str, Any]], keys: list[str], x: str, metric: str
                 ) -> tuple[dict[str, list[tuple[float, float]]], list[str] | None]:
    """``metric`` against ``x``: (series name -> [(x, y)], the categories of a categorical
    ``x`` or None for a numeric one); one series per combination of the other keys.

    Raises:
        DataError: no job has the metric.
    """
    raw = [j["overrides"].get(x, "") for j in jobs]
    numeric = all(_number(v) is not None for v in raw)
    categories = list(dict.fromkeys(raw))
    series: dict[str, list[tuple[float, float]]] = {}
    for job, value in zip(jobs, raw):
        y = _lookup(job["metrics"], metric)
        if y is None:
            continue
        name = job_label(job, [k for k in keys if k != x]) or metric
        pos = _number(value) if numeric else float(categories.index(value))
        series.setdefault(name, []).append((pos, y))
    if not series:
        raise DataError(Path(x), f"no job of the sweep has the metric {metric!r} in its "
                                 f"metrics.json (regions.metrics such as noc.d1)")
    return series, None if numeric else categories


#: The unit of each metric on the plots' axes (a metric not listed has none).
UNITS = {"d1": "%", "epe": "px", "density": "%", "overlap": "%", "bad1": "%", "bad2": "%",
         "bad3": "%", "accuracy": "%", "rmse": "m", "rmse_log": "", "abs_rel": "", "sq_rel": "m"}


def axis_label(metric: str) -> str:
    """``noc.d1`` -> ``noc d1 (%)``: a metric's name on an axis, with its unit."""
    unit = UNITS.get(metric.rsplit(".", 1)[-1], "")
    return f"{metric.replace('.', ' ')}" + (f" ({unit})" if unit else "")


def failed_positions(jobs: list[dict[str, Any]], x: str, categories: list[str] | None
                     ) -> list[tuple[float, str]]:
    """Where along ``x`` the jobs without metrics sit, with their job numbers."""
    spots = []
    for job in jobs:
        if job["metrics"] is not None:
            continue
        value = job["overrides"].get(x, "")
        pos = _number(value) if categories is None else (
            float(categories.index(value)) if value in categories else None)
        if pos is not None:
            spots.append((pos, str(job["job"])))
    return spots


def plot_sweep_matplotlib(jobs: list[dict[str, Any]], keys: list[str], x: str,
                          metrics: list[str], stem: Path) -> list[Path]:
    """One panel per metric against ``x`` (lines, or grouped bars for a categorical ``x``),
    each axis with its unit, the jobs without metrics marked where they would be, and, for a
    sweep of proxies (densities under 100%), a panel of D1 against density (Table 1's
    trade-off); written as ``stem.png`` and ``stem.svg``; returns the two paths. Metrics no
    job has are left out (said on stdout).

    Raises:
        DataError: no job has any of the metrics.
    """
    import matplotlib

    matplotlib.use("Agg")  # files only, no display
    import matplotlib.pyplot as plt
    import numpy as np

    panels, missing = {}, None
    for metric in metrics:
        try:
            panels[metric] = sweep_series(jobs, keys, x, metric)
        except DataError as exc:
            missing = missing or exc
            print(f"no job has {metric}: left out of the plot")
    if not panels:
        raise missing or DataError(Path(x), "task.metric names no metric (e.g. noc.d1)")
    trade = trade_off(jobs, keys)
    count = len(panels) + (trade is not None)
    fig, axes = plt.subplots(1, count, figsize=(4.4 * count, 3.6), squeeze=False)
    for ax, (metric, (series, categories)) in zip(axes[0], panels.items()):
        if categories is None:
            for name, points in series.items():
                xs, ys = zip(*sorted(points))
                ax.plot(xs, ys, marker="o", label=name)
        else:
            width = 0.8 / len(series)
            for i, (name, points) in enumerate(series.items()):
                xs, ys = zip(*points)
                ax.bar(np.asarray(xs) + (i - (len(series) - 1) / 2) * width, ys, width,
                       label=name)
            ax.set_xticks(range(len(categories)), categories, rotation=20, ha="right")
        for pos, job in failed_positions(jobs, x, categories):
            ax.axvline(pos, color="tab:red", linestyle=":", linewidth=1.2)
            ax.annotate(f"job {job}: no metrics", (pos, 0.97), xycoords=("data", "axes fraction"),
                        rotation=90, va="top", ha="right", fontsize="x-small", color="tab:red")
        ax.set_xlabel(x)
        ax.set_ylabel(axis_label(metric))
        ax.set_title(f"{metric} against {x}")
        ax.grid(alpha=0.3)
        if len(series) > 1:
            ax.legend(fontsize="small")
    if trade is not None:
        ax = axes[0][-1]
        for name, (density, d1) in trade.items():
            ax.scatter([density], [d1], label=name)
            ax.annotate(name, (density, d1), textcoords="offset points", xytext=(4, 4),
                        fontsize="x-small")
        ax.set_xlabel(axis_label("noc.density"))
        ax.set_ylabel(axis_label("noc.d1"))
        ax.set_title("D1 against density (noc)")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    paths = [stem.with_suffix(".png"), stem.with_suffix(".svg")]
    for path in paths:
        tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
        fig.savefig(tmp, dpi=120)
        tmp.replace(path)  # atomic, as every file revlight writes
    plt.close(fig)
    return paths


def trade_off(jobs: list[dict[str, Any]], keys: list[str]) -> dict[str, tuple[float, float]] | None:
    """Job label -> (noc density, noc D1) for a sweep of sparse labels (some density under
    100%: proxies, consensus), or None for a sweep of dense maps or without both metrics."""
    points = {}
    for job in jobs:
        density, d1 = _lookup(job["metrics"], "noc.density"), _lookup(job["metrics"], "noc.d1")
        if density is not None and d1 is not None:
            name = job_label(job, keys) or str(job["job"])
            points[name] = (density, d1)
    if len(points) < 2 or all(density >= 99.95 for density, _ in points.values()):
        return None
    return points


#: Where a job's map of a frame is looked for, in this order (a pipeline job's stage folders
#: included): a network's predictions, the consensus, proxies.
MAP_FOLDERS = ("predictions", "consensus", "proxies")


def job_map(folder: Path, frame: str) -> Path | None:
    """The job's disparity map of ``frame`` (``<folder>/**/<MAP_FOLDERS>/<frame>.png``; a
    pipeline job's stage folders are read through its ``stages.json``), or None."""
    roots = [folder]
    stages = folder / "stages.json"
    if stages.is_file():
        recorded = io.read_json(stages, "a pipeline run's stages.json")
        roots += [Path(stage["folder"]) for stage in (recorded or {}).values()
                  if isinstance(stage, dict) and stage.get("folder")][::-1]  # latest first
    for kind in MAP_FOLDERS:
        for root in roots:
            found = sorted(root.glob(f"**/{kind}/{frame}.png"))
            if found:
                return found[0]
    return None


def sweep_sheet(jobs: list[dict[str, Any]], keys: list[str], sweep_dir: Path, frame: str,
                max_disp: float | None = None) -> Path:
    """``DIR/report_<frame>.png``: the frame's map of every job that has one, side by side with
    its error against the ground truth (``revlight.viz.comparison_sheet``, legends below),
    labelled with the job's swept values; the frame is read with the first such job's data
    config (its ``data``, else its ``test_data``).

    Raises:
        DataError: no job has a map of ``frame``, or its dataset has no such frame.
    """
    from revlight.data.module import dataset_from_config
    from revlight.viz import comparison_sheet

    maps, config = {}, None
    for job in jobs:
        path = job_map(sweep_dir / job["job"], frame)
        if path is None:
            continue
        name = job_label(job, keys) or f"job {job['job']}"
        maps[f"{job['job']}: {name}"] = io.read_disparity(path)
        config = config or _load_yaml(sweep_dir / job["job"] / ".hydra" / "config.yaml")
    if not maps:
        raise DataError(sweep_dir, f"no job holds a map of frame {frame!r} (looked for "
                                   f"{', '.join(f'{k}/{frame}.png' for k in MAP_FOLDERS)})")
    sample = None
    for data in (config.get("data"), config.get("test_data")):
        if data is None:
            continue
        dataset = dataset_from_config(data)
        if frame in dataset.ids:
            sample = dataset[dataset.ids.index(frame)]
            break
    if sample is None or "gt" not in sample:
        raise DataError(sweep_dir, f"frame {frame!r} with ground truth is in neither the data "
                                   "nor the test_data of the jobs' config")
    plane = lambda key: sample[key][0].numpy() if key in sample else None  # noqa: E731
    sheet = comparison_sheet(sample["left"].permute(1, 2, 0).numpy(), plane("gt"),
                             plane("gt_noc"), maps, max_disp)
    return io.write_image(sweep_dir / f"report_{frame}.png", sheet)


def _metrics(value: Any) -> list[str]:
    """``task.metric`` as a list: one name, a comma-separated string, or a list."""
    if isinstance(value, str):
        return [m.strip() for m in value.split(",") if m.strip()]
    return [str(m) for m in value]


def report(cfg: Any) -> dict[str, Any]:
    """The task: summarise the sweep of ``sweep_dir``; returns the rows and the files written."""
    if cfg.get("sweep_dir") is None:
        raise DataError(Path("."), "task=report needs sweep_dir=DIR (a multirun's sweep folder, "
                                   "e.g. multirun/pipeline/2026-01-01_12-00-00)")
    sweep_dir = Path(cfg.sweep_dir)
    jobs = read_jobs(sweep_dir)
    keys = swept_keys(jobs)
    table = format_report(jobs, keys, tuple(_metrics(cfg.task.get("columns") or SHOWN)))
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
        import importlib.util

        metrics = _metrics(cfg.task.metric)
        if importlib.util.find_spec("matplotlib") is None:
            print("no plot: matplotlib is not installed (pip install 'revlight[plot]'); the "
                  "table is complete")
        else:
            png, svg = plot_sweep_matplotlib(jobs, keys, x, metrics, sweep_dir / "report")
            files["plot"], files["svg"] = str(png), str(svg)
            print(f"plot of {', '.join(metrics)} against {x}: {files['plot']}")
    if cfg.task.get("frame") is not None:
        chosen = (cfg.get("viz") or {}).get("max_disp")
        files["sheet"] = str(sweep_sheet(jobs, keys, sweep_dir, str(cfg.task.frame),
                                         float(chosen) if chosen else None))
        print(f"frame {cfg.task.frame} of every job: {files['sheet']}")
    return {"swept": keys, "jobs": jobs, **files}
