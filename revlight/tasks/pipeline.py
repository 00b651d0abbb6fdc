"""``task=pipeline``: the stages an experiment lists, each cached under a key of its inputs.

Stages, in data-flow order: ``proxies`` -> ``train_mcn`` -> ``distill`` -> ``train_stereo``
-> ``evaluate`` (an experiment lists any subset, e.g. a prefix for Table 1's proxy rows).
Each runs the task of the same name on the composed config with

- ``task`` replaced by that task's own settings (``conf/task/<stage>.yaml``),
- the experiment's ``task.settings.<stage>`` merged in (a part of the whole config, such as
  ``{trainer: {max_steps: 800}}`` or ``{data: {split: testing}}``; its ``task`` part sets the
  stage's task settings),
- its inputs wired from the stages before it (``proxies``, ``ckpt``),
- ``output_dir`` = ``<cache>/<stage>-<key>``, where ``key`` hashes the parts of the config
  the stage reads and the keys of the stages it reads from, and ``<cache>`` is
  ``task.cache_dir`` (default: the pipeline's ``output_dir``).

Experiments that share a ``task.cache_dir`` share their common stages: ``psmnet_mcn_bmw`` and
``stereodepth_mcn_bmw`` then compute the proxies, the MCN and the consensus once. A stage runs
under an exclusive lock on ``<cache>/.locks/<stage>-<key>``, so parallel jobs of a sweep
(``hydra/launcher=joblib``) that need the same stage wait for the first one and reuse it (the
lock is ``fcntl.flock``: reliable on local disks, not on every network file system). Under
``trainer=ddp`` every rank runs every stage (each task splits its work between them), rank 0
alone takes the locks and writes ``stage.json`` and the results; the other ranks follow the
``stage.json`` files they find. Parallel sweep jobs that each use several processes should
not share a ``task.cache_dir``: a job's other ranks do not wait for its rank 0's lock.

A stage whose folder holds ``stage.json`` with its key is finished and skipped; a changed
setting changes the key of its stage and of every stage after it, which then run in new
folders (older results stay); an interrupted stage reruns in its folder, where its task
resumes (per frame for proxies and distill, from ``last.ckpt`` for training). The final
evaluation's table is printed and written to ``<output_dir>/metrics.json`` and ``.md``, and
``<output_dir>/stages.json`` names each stage's folder.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import logging
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from revlight.data.io import atomic_write_text
from revlight.tasks.common import output_dir, write_metrics

log = logging.getLogger("revlight")

STAGES = ("proxies", "train_mcn", "distill", "train_stereo", "evaluate")
#: The top-level config keys each stage reads (besides its task settings and its inputs).
READS = {
    "proxies": ("data", "proxy", "seed"),
    "train_mcn": ("data", "completion", "trainer", "seed"),
    "distill": ("data", "consensus", "seed"),
    "train_stereo": ("data", "backbone", "loss", "trainer", "seed"),
    "evaluate": ("data",),
}
#: What ``train_stereo`` learns from: ``consensus`` (distill's output), ``proxies`` (the
#: proxies stage's), or a source computed per batch (``lidar``, ``gt``), or none (``photo``).
SUPERVISION = ("consensus", "proxies", "lidar", "lidar_filtered", "gt", "photo")
STAGE_FILE = "stage.json"


def task_settings(stage: str) -> DictConfig:
    """A task's own settings, ``conf/task/<stage>.yaml``."""
    return _group_config("task", stage)


def stage_config(cfg: DictConfig, stage: str, settings: dict[str, Any]) -> DictConfig:
    """The config a stage's task runs with (before its inputs and output_dir are set).

    The ``evaluate`` stage reads the dataset config ``test_data`` names, when set (the
    cross-dataset experiments), instead of ``data``. The other stages read the first
    ``data.schedule.train_frames`` frames of the training split, where the schedule says so
    and ``data.limit`` does not.
    """
    node = OmegaConf.to_container(cfg, resolve=False)
    node.pop("hydra", None)
    node["task"] = OmegaConf.to_container(task_settings(stage), resolve=False)
    if stage == "evaluate" and cfg.get("test_data"):
        node["data"] = OmegaConf.to_container(_group_config("data", str(cfg.test_data)), resolve=False)
        settings = {k: v for k, v in (settings or {}).items() if k != "data"}
    frames = OmegaConf.select(cfg, "data.schedule.train_frames")
    if stage != "evaluate" and frames is not None and node["data"].get("limit") is None:
        node["data"]["limit"] = int(frames)  # the schedule's share of the training split
    out = OmegaConf.create(node)
    if settings:
        OmegaConf.set_struct(out, False)
        out = OmegaConf.merge(out, settings)
    return out


def stage_key(stage_cfg: DictConfig, stage: str, upstream: dict[str, str]) -> str:
    """A short hash of what the stage reads: its task settings, the keys it reads, and the
    keys of the stages it reads from."""
    resolved = OmegaConf.to_container(stage_cfg, resolve=True)
    reads = {k: resolved.get(k) for k in READS[stage]}
    if isinstance(reads.get("data"), dict):
        # The schedule reaches a stage through its settings (trainer, task, data.limit), and
        # the scale through the components' configs, all hashed resolved: an entry for
        # other stages changes nothing here.
        reads["data"] = {k: v for k, v in reads["data"].items() if k not in ("schedule", "scale")}
    reads["task"] = resolved["task"]
    if stage == "train_stereo" and resolved.get("proxies") is None:
        reads["proxy"] = resolved.get("proxy")
    blob = json.dumps({"stage": stage, "reads": reads, "upstream": upstream}, sort_keys=True,
                      default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:10]


def pipeline(cfg: Any) -> dict[str, Any]:
    """The task: run ``task.stages`` in order, reusing finished ones."""
    from revlight.app import run
    from revlight.metrics import metrics_table

    out = output_dir(cfg)
    cache = Path(cfg.task.get("cache_dir") or out)
    cache.mkdir(parents=True, exist_ok=True)
    stages = list(cfg.task.stages)
    unknown = [s for s in stages if s not in STAGES]
    if unknown:
        raise ValueError(f"unknown pipeline stage(s) {unknown}; known: {', '.join(STAGES)}")
    stages = [s for s in STAGES if s in stages]  # data-flow order
    supervision = str(cfg.task.supervision)
    if supervision not in SUPERVISION:
        raise ValueError(f"unknown supervision '{supervision}'; known: {', '.join(SUPERVISION)}")
    all_settings = OmegaConf.to_container(cfg.task.get("settings") or {}, resolve=False)
    keys: dict[str, str] = {}
    folders: dict[str, Path] = {}
    results: dict[str, Any] = {}
    # Right-view labels, as the authors' code trains: the MCN's right-view samples (its
    # views=authors), and the stereo network's flip-and-swap on right-view proxies or
    # right-view consensus (distilled from the right-view proxies).
    right_views = "train_mcn" in stages and str(OmegaConf.select(stage_config(
        cfg, "train_mcn", all_settings.get("train_mcn") or {}), "task.views",
        default="mirror")) == "authors"
    stereo_right = "train_stereo" in stages and supervision in ("consensus", "proxies")
    for stage in stages:
        scfg = stage_config(cfg, stage, all_settings.get(stage) or {})
        upstream: dict[str, str] = {}
        if stage == "proxies" and (right_views or stereo_right):
            scfg.task.right = True
        if stage == "train_mcn" and right_views:
            scfg.task.proxies_right = str(_folder(folders, "proxies", stage) / "proxies_right")
        if stage == "distill" and stereo_right and supervision == "consensus":
            scfg.task.right = True
            scfg.task.proxies_right = str(_folder(folders, "proxies", stage) / "proxies_right")
        if stage == "train_stereo" and stereo_right:
            source = ("distill", "consensus_right") if supervision == "consensus" else (
                "proxies", "proxies_right")
            scfg.task.proxies_right = str(_folder(folders, source[0], stage) / source[1])
        if stage in ("train_mcn", "distill") or (stage == "train_stereo" and supervision in ("consensus", "proxies")):
            upstream["proxies"] = _need(keys, "proxies", stage)
            scfg.proxies = str(folders["proxies"] / "proxies")
        if stage == "distill":
            upstream["train_mcn"] = _need(keys, "train_mcn", stage)
            scfg.ckpt = str(folders["train_mcn"] / "checkpoints" / "last.ckpt")
        if stage == "train_stereo":
            if supervision == "consensus":
                upstream["distill"] = _need(keys, "distill", stage)
                scfg.proxies = str(folders["distill"] / "consensus")
            elif supervision in ("lidar", "lidar_filtered", "gt"):
                scfg.proxies = None
                scfg.proxy = _group_config("proxy", supervision)  # its ${matcher} resolves in scfg
            elif supervision == "photo":
                scfg.proxies = None
                scfg.loss = _group_config("loss", "photo")
        if stage == "evaluate":
            upstream["train_stereo"] = _need(keys, "train_stereo", stage)
            scfg.ckpt = str(folders["train_stereo"] / "checkpoints" / "last.ckpt")
            scfg.predictions = None
        key = stage_key(scfg, stage, upstream)
        folder = cache / f"{stage}-{key}"
        keys[stage], folders[stage] = key, folder
        scfg.output_dir = str(folder)
        with _locked(cache / ".locks" / f"{stage}-{key}"):
            results[stage] = _run_stage(run, scfg, stage, key, folder, upstream)
    if _rank() != 0:
        return None
    atomic_write_text(out / "stages.json", json.dumps(
        {s: {"folder": str(folders[s]), "key": keys[s]} for s in stages}, indent=2) + "\n")
    final = next((results[s] for s in ("evaluate", "distill", "proxies") if isinstance(results.get(s), dict)
                  and "noc" in results[s]), None)
    if final is not None:
        table = metrics_table(final)
        summary = stage_summary(results, stages)
        if summary:
            table = f"{table}\n\nWhat each stage achieved:\n\n{summary}"
        write_metrics(out, final, table)
        name = cfg.get("experiment_name") or "pipeline"
        print(f"\n{name}: {' -> '.join(stages)} in {out}\n\n{table}")
    return {"stages": {s: str(folders[s]) for s in stages}, "metrics": final}


#: The stages whose results are scored against ground truth, and what each row names.
SCORED = {"proxies": "proxies (training split)", "distill": "consensus (training split)",
          "evaluate": "stereo network (evaluation split)"}


def stage_summary(results: dict[str, Any], stages: list[str]) -> str:
    """A markdown table of the scored stages' Noc density, D1 and EPE (and All D1): the
    proxies and consensus the network learnt from beside its own score; empty when no stage
    was scored (a split without ground truth)."""
    rows = []
    for stage in stages:
        result = results.get(stage)
        if stage in SCORED and isinstance(result, dict) and "noc" in result:
            noc, all_ = result["noc"], result.get("all", {})
            cells = [noc.get("density"), noc.get("d1"), noc.get("epe"), all_.get("d1")]
            rows.append(f"| {SCORED[stage]} | " + " | ".join(
                "-" if v is None else f"{float(v):.2f}" for v in cells) + " |")
    if not rows:
        return ""
    return "\n".join(["| stage | density Noc (%) | D1 Noc (%) | EPE Noc (px) | D1 All (%) |",
                      "|:--|--:|--:|--:|--:|", *rows])


def _run_stage(run: Any, scfg: DictConfig, stage: str, key: str, folder: Path,
               upstream: dict[str, str]) -> Any:
    """The stage's result: read from its finished folder, or computed there."""
    marker = folder / STAGE_FILE
    if marker.is_file() and json.loads(marker.read_text()).get("key") == key:
        log.info("pipeline: %s is done (%s), reused", stage, folder)
        return json.loads(marker.read_text()).get("result")
    log.info("pipeline: running %s in %s", stage, folder)
    start = time.perf_counter()
    result = run(scfg)
    seconds = time.perf_counter() - start
    if _rank() != 0:  # rank 0 records the stage
        return result
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_text(marker, json.dumps(
        {"key": key, "stage": stage, "seconds": round(seconds, 1), "upstream": upstream,
         "config": OmegaConf.to_container(scfg, resolve=True), "result": result},
        indent=2, sort_keys=True, default=str) + "\n")
    return result


def _rank() -> int:
    """This process's rank under ``trainer=ddp`` (0 alone): Lightning's, read from the
    launcher's environment (the ranks it starts, SLURM's tasks)."""
    from lightning.fabric.utilities.rank_zero import rank_zero_only

    return int(getattr(rank_zero_only, "rank", 0) or 0)


@contextlib.contextmanager
def _locked(path: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``path`` (another process taking it waits). Lock files live
    apart from the stage folders, so a listing of the cache shows only stages. Under
    ``trainer=ddp`` only rank 0 locks: the other ranks run each stage beside it."""
    if _rank() != 0:
        yield
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _folder(folders: dict[str, Path], stage: str, by: str) -> Path:
    if stage not in folders:
        raise ValueError(f"pipeline stage '{by}' needs the '{stage}' stage before it; add it to "
                         f"task.stages")
    return folders[stage]


def _need(keys: dict[str, str], stage: str, by: str) -> str:
    if stage not in keys:
        raise ValueError(f"pipeline stage '{by}' needs the '{stage}' stage before it; add it to "
                         f"task.stages")
    return keys[stage]


def _group_config(group: str, name: str) -> DictConfig:
    """Option ``name`` of config group ``group`` (revlight's own, or a plugin's conf/)."""
    import revlight.conf
    from revlight import plugins

    for root in [Path(revlight.conf.__file__).parent] + [conf for _, conf in plugins.conf_dirs()]:
        path = Path(root) / group / f"{name}.yaml"
        if path.is_file():
            return OmegaConf.load(path)
    raise ValueError(f"no {group} config '{name}'")
