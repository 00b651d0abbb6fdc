"""``task=pipeline``: run ``task.stages`` in data-flow order, reusing finished ones."""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from revlight import stopping
from revlight.data.io import atomic_write_text
from revlight.pipeline.cache import locked, run_stage, stage_key
from revlight.pipeline.contract import Stage, holds
from revlight.pipeline.wiring import input_keys, stages, supervisions, wire
from revlight.registry import registry
from revlight.tables import markdown_table
from revlight.tasks.claim import made_of
from revlight.tasks.common import output_dir, rank, write_metrics

log = logging.getLogger("revlight")


def run_task(cfg: DictConfig) -> Any:
    """Run the registered task ``cfg.task.name`` on ``cfg`` under its folder's claim (the
    process settings are the running app's)."""
    from revlight.tasks.claim import run_claimed

    tasks = registry("task")
    log.info("running %s", tasks.describe(cfg.task.name))
    return run_claimed(tasks.get(cfg.task.name), cfg)


@made_of(None)  # its folder locked; each stage's folder holds its own settings
def pipeline(cfg: Any) -> dict[str, Any] | None:
    """The task: run ``task.stages`` in order, reusing finished ones."""
    from revlight.metrics import metrics_table

    out = output_dir(cfg)
    cache = Path(cfg.task.get("cache_dir") or out)
    cache.mkdir(parents=True, exist_ok=True)
    table = stages()
    listed = list(cfg.task.stages)
    unknown = [s for s in listed if s not in table]
    if unknown:
        raise ValueError(f"unknown pipeline stage(s) {unknown}; known: {', '.join(table)}")
    names = [s for s in table if s in listed]  # data-flow order
    supervision = str(cfg.task.supervision)
    known = supervisions(table)
    if supervision not in known:
        raise ValueError(f"unknown supervision '{supervision}'; known: {', '.join(known)}")
    configs, wired = wire(cfg, names, table)
    for stage in names:
        if table[stage].needs_gt:
            require_ground_truth(cfg, stage, table[stage], configs[stage])
    keys: dict[str, str] = {}
    folders: dict[str, Path] = {}
    results: dict[str, Any] = {}
    for stage in names:
        row, scfg = table[stage], configs[stage]
        for key in input_keys(table, stage):
            OmegaConf.update(scfg, key, None, force_add=True)  # unwired inputs: none
        upstream: dict[str, str] = {}
        for given in wired[stage]:
            upstream[given.stage] = keys[given.stage]
            OmegaConf.update(scfg, given.key, str(folders[given.stage] / given.output),
                             force_add=True)
        groups = tuple(c.group for c in row.choices if holds(c.when, cfg.task, scfg))
        key = stage_key(scfg, stage, (*row.reads, *groups), upstream)
        folder = cache / f"{stage}-{key}"
        keys[stage], folders[stage] = key, folder
        scfg.output_dir = str(folder)
        stopping.check(f"before the pipeline's stage {stage}")
        with locked(cache / ".locks" / f"{stage}-{key}"):
            results[stage] = run_stage(run_task, scfg, stage, key, folder, upstream)
    if rank() != 0:
        return None
    atomic_write_text(out / "stages.json", json.dumps(
        {s: {"folder": str(folders[s]), "key": keys[s]} for s in names}, indent=2) + "\n")
    final = next((results[s] for s in reversed(names) if table[s].scored
                  and isinstance(results.get(s), dict) and "all" in results[s]), None)
    if final is not None:
        text = metrics_table(final)
        summary = stage_summary(results, names, table)
        if summary:
            text = f"{text}\n\nWhat each stage achieved:\n\n{summary}"
        write_metrics(out, final, text)
        name = cfg.get("experiment_name") or "pipeline"
        print(f"\n{name}: {' -> '.join(names)} in {out}\n\n{text}")
    return {"stages": {s: str(folders[s]) for s in names}, "metrics": final}


def require_ground_truth(cfg: DictConfig, stage: str, row: Stage, stage_cfg: DictConfig) -> None:
    """Stop, in one line naming it, where the data a stage scores has no ground truth.

    Raises:
        DataError: the stage's dataset has no frame, or its first frame no ground truth.
    """
    from revlight.data.io import DataError
    from revlight.data.module import dataset_from_config

    dataset = dataset_from_config(stage_cfg.data)
    if len(dataset) and "gt" in dataset[0]:
        return
    named = row.data_from and cfg.get(row.data_from)
    source = f"{row.data_from}={named}" if named else f"data={dataset.name}"
    raise DataError(dataset.root, f"{source} (split '{dataset.split}') has no ground truth, which the "
                                  f"pipeline's {stage} stage scores against (Table 1): choose "
                                  f"a split with ground truth, e.g. test_data=kitti2015 "
                                  f"(its training frames)")


def stage_summary(results: dict[str, Any], names: list[str], table: dict[str, Stage]) -> str:
    """A markdown table of the scored stages' Noc density, D1 and EPE (and All D1): the
    proxies and consensus the network learnt from beside its own score; empty when no stage
    was scored (a split without ground truth)."""
    rows = []
    for stage in names:
        result, name = results.get(stage), table[stage].scored
        if name and isinstance(result, dict) and "noc" in result:
            noc, all_ = result["noc"], result.get("all", {})
            cells = [noc.get("density"), noc.get("d1"), noc.get("epe"), all_.get("d1")]
            rows.append([name, *("-" if v is None else f"{float(v):.2f}" for v in cells)])
    if not rows:
        return ""
    return markdown_table(["stage", "density Noc (%)", "D1 Noc (%)", "EPE Noc (px)",
                           "D1 All (%)"], rows, "lrrrr")
