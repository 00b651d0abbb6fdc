"""``task=pipeline``: the stages an experiment lists, each cached under a key of its inputs.

Stages, in data-flow order: ``proxies`` -> ``train_mcn`` -> ``distill`` -> ``train_stereo``
-> ``evaluate`` on the training data, and the test data's ``test_proxies`` -> ``test_distill``
(Table 1's protocol: the MCN trained on the training data labels frames it never saw, which
are scored against their ground truth). An experiment lists any subset: Table 1's rows list
``test_proxies`` (BM/W, SGM/L) or ``proxies, train_mcn, test_proxies, test_distill``; Table
3's, the training stages and ``evaluate``. The test data is ``test_data`` (a dataset config,
such as ``kitti2015``), else ``data`` at ``schedule.test_split``.
:data:`STAGES` is their table: for each, the task it runs, the config keys its cache key
hashes, its inputs (which earlier stage's output feeds which of its config keys, and when),
the config group options it runs with, and its outputs. Each stage runs its task on the
composed config with

- ``task`` replaced by that task's own settings (``task=<stage>`` as Hydra composes it, from
  revlight's ``conf/task/`` or a plugin's),
- the experiment's ``task.settings.<stage>`` merged in (a part of the whole config, such as
  ``{trainer: {max_steps: 800}}`` or ``{data: {split: testing}}``; its ``task`` part sets the
  stage's task settings; the defaults read the ``schedule`` group),
- its inputs wired from the stages before it (``proxies``, ``ckpt``, ``task.proxies_right``),
- ``output_dir`` = ``<cache>/<stage>-<key>``, where ``key`` hashes the parts of the config
  the stage reads and the keys of the stages it reads from, and ``<cache>`` is
  ``task.cache_dir`` (default: the pipeline's ``output_dir``).

Right-view labels are wired as the authors' code trains: an output that a stage writes only
when asked (``proxies_right/`` and ``consensus_right/``, under ``task.right``) is asked for
when a later stage reads it: the MCN's right-view samples (``task.views=authors``) read the
right-view proxies, and the stereo network's flip-and-swap reads the right-view consensus,
which distill computes from the right-view proxies.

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
import copy
import dataclasses
import fcntl
import functools
import hashlib
import json
import logging
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from revlight.data.io import atomic_write_text
from revlight.tables import markdown_table
from revlight.tasks.common import output_dir, write_metrics

log = logging.getLogger("revlight")


@dataclasses.dataclass(frozen=True)
class Output:
    """A file or folder a stage writes in its folder.

    Attributes:
        path: its path inside the stage's folder.
        switch: the stage's config key that turns it on (``task.right``), set true by the
            pipeline when a later stage reads it; None: always written.
    """

    path: str
    switch: str | None = None


@dataclasses.dataclass(frozen=True)
class Input:
    """An earlier stage's output, given to a stage as the value of one of its config keys.

    Attributes:
        key: the config key set to the output's path (``proxies``, ``ckpt``,
            ``task.proxies_right``); null where the input is not wired.
        stage: the earlier stage that writes it.
        output: its path in that stage's folder (one of that stage's ``outputs``).
        when: the condition under which it is wired (None: always), ``KEY=VALUE``: see
            :func:`holds`.
    """

    key: str
    stage: str
    output: str
    when: str | None = None


@dataclasses.dataclass(frozen=True)
class Choice:
    """A config group option a stage runs with instead of the pipeline's, under a condition
    (``when``, as :class:`Input`'s); the group then joins the keys the stage's key hashes."""

    group: str
    option: str
    when: str | None = None


@dataclasses.dataclass(frozen=True)
class Stage:
    """One row of the stage table.

    Attributes:
        task: the registered task it runs, with that task's own settings (``task=<task>``).
        reads: the top-level config keys its cache key hashes, besides ``task``, the groups
            of its choices and the keys of the stages it reads from.
        inputs: the earlier stages' outputs it is given.
        outputs: what it writes in its folder.
        choices: config group options it runs with, under conditions.
        clears: top-level keys set to null (paths the pipeline's own config may hold that the
            task would read instead of its inputs).
        data_from: a top-level key naming a ``data`` option that replaces ``data`` where set
            (``test_data``), the stage's ``task.settings`` ``data`` part then left out.
        train_frames: whether it reads only the first ``schedule.train_frames`` frames of the
            dataset (where the schedule sets it and ``data.limit`` does not).
        scored: the row its result names in the final table where it is scored against ground
            truth (None: no row).
        needs_gt: its data must have ground truth (the pipeline stops before any stage runs
            when it has none).
    """

    task: str
    reads: tuple[str, ...]
    inputs: tuple[Input, ...] = ()
    outputs: tuple[Output, ...] = ()
    choices: tuple[Choice, ...] = ()
    clears: tuple[str, ...] = ()
    data_from: str | None = None
    train_frames: bool = False
    scored: str | None = None
    needs_gt: bool = False

    def output(self, path: str) -> Output:
        for output in self.outputs:
            if output.path == path:
                return output
        raise KeyError(f"stage of task {self.task} writes no {path}")


#: What ``train_stereo`` learns from (``task.supervision``): ``consensus`` (distill's output),
#: ``proxies`` (the proxies stage's), a source computed per batch (``lidar``,
#: ``lidar_filtered``, ``gt``: the ``proxy`` group's option of that name), or none (``photo``:
#: the ``loss`` group's ``photo``).
SUPERVISION = ("consensus", "proxies", "lidar", "lidar_filtered", "gt", "photo")
_CONSENSUS, _PROXIES = "pipeline.supervision=consensus", "pipeline.supervision=proxies"

#: The stages, in data-flow order.
STAGES: dict[str, Stage] = {
    "proxies": Stage(
        task="proxies",
        reads=("data", "proxy", "seed"),
        outputs=(Output("proxies"), Output("proxies_right", switch="task.right"),
                 Output("metrics.json")),
        train_frames=True,
        scored="proxies (training split)",
    ),
    "train_mcn": Stage(
        task="train_mcn",
        reads=("data", "completion", "trainer", "seed"),
        inputs=(Input("proxies", "proxies", "proxies"),
                # the authors' right-view samples learn from the right-view proxies
                Input("task.proxies_right", "proxies", "proxies_right", when="task.views=authors")),
        outputs=(Output("checkpoints/last.ckpt"),),
        train_frames=True,
    ),
    "distill": Stage(
        task="distill",
        reads=("data", "consensus", "seed"),
        inputs=(Input("proxies", "proxies", "proxies"),
                Input("ckpt", "train_mcn", "checkpoints/last.ckpt"),
                # the right view's consensus, where a later stage reads it, from its proxies
                Input("task.proxies_right", "proxies", "proxies_right", when="task.right=true")),
        outputs=(Output("consensus"), Output("consensus_right", switch="task.right"),
                 Output("variance"), Output("metrics.json")),
        train_frames=True,
        scored="consensus (training split)",
    ),
    "train_stereo": Stage(
        task="train_stereo",
        reads=("data", "backbone", "loss", "trainer", "seed"),
        inputs=(Input("proxies", "distill", "consensus", when=_CONSENSUS),
                Input("task.proxies_right", "distill", "consensus_right", when=_CONSENSUS),
                Input("proxies", "proxies", "proxies", when=_PROXIES),
                Input("task.proxies_right", "proxies", "proxies_right", when=_PROXIES)),
        choices=(Choice("proxy", "lidar", when="pipeline.supervision=lidar"),
                 Choice("proxy", "lidar_filtered", when="pipeline.supervision=lidar_filtered"),
                 Choice("proxy", "gt", when="pipeline.supervision=gt"),
                 Choice("loss", "photo", when="pipeline.supervision=photo")),
        outputs=(Output("checkpoints/last.ckpt"),),
        train_frames=True,
    ),
    # Table 1: the proxies and the consensus of the test data, scored against its ground truth
    "test_proxies": Stage(
        task="proxies",
        reads=("data", "proxy", "seed"),
        outputs=(Output("proxies"), Output("metrics.json")),
        data_from="test_data",
        scored="proxies (test data)",
        needs_gt=True,
    ),
    "test_distill": Stage(
        task="distill",
        reads=("data", "consensus", "seed"),
        inputs=(Input("proxies", "test_proxies", "proxies"),
                Input("ckpt", "train_mcn", "checkpoints/last.ckpt")),
        outputs=(Output("consensus"), Output("variance"), Output("metrics.json")),
        data_from="test_data",
        scored="consensus (test data)",
        needs_gt=True,
    ),
    "evaluate": Stage(
        task="evaluate",
        reads=("data",),
        inputs=(Input("ckpt", "train_stereo", "checkpoints/last.ckpt"),),
        outputs=(Output("metrics.json"), Output("metrics.md"), Output("predictions")),
        clears=("predictions",),
        data_from="test_data",
        scored="stereo network (evaluation split)",
    ),
}
STAGE_FILE = "stage.json"


def holds(when: str | None, pipeline_task: Any, stage_cfg: Any) -> bool:
    """Whether a table condition holds: None always does; ``KEY=VALUE`` compares the value of
    ``KEY`` in the stage's config (``task.views``), or in the pipeline's own task settings for
    ``pipeline.KEY`` (``pipeline.supervision``), with ``VALUE`` as text (``true``, ``authors``)."""
    if when is None:
        return True
    key, _, value = when.partition("=")
    if key.startswith("pipeline."):
        actual = OmegaConf.select(pipeline_task, key[len("pipeline."):])
    else:
        actual = OmegaConf.select(stage_cfg, key)
    return str(actual).lower() == value.lower()


def compose_option(group: str, option: str, debug: str | None = None) -> dict[str, Any]:
    """Option ``option`` of config group ``group`` as ``python -m revlight group=option``
    composes it (its defaults list included), from revlight's configs or a plugin's ``conf/``;
    interpolations are kept, to resolve in the config the option joins. With ``debug``
    (``tiny``), as ``debug=<debug>`` shrinks it.

    Raises:
        ValueError: no such option, with the options there are.
    """
    from revlight import plugins
    from revlight._hydra import install_search_path

    install_search_path()
    dirs = tuple(str(conf) for _, conf in plugins.conf_dirs())
    return copy.deepcopy(_composed(group, option, dirs, debug))


@functools.lru_cache(maxsize=None)
def _composed(group: str, option: str, plugin_dirs: tuple[str, ...],
              debug: str | None) -> dict[str, Any]:
    """:func:`compose_option`, once per search path (``plugin_dirs``: the plugins' folders)."""
    from hydra import version
    from hydra._internal.config_loader_impl import ConfigLoaderImpl
    from hydra._internal.utils import create_config_search_path
    from hydra.errors import HydraException
    from hydra.types import RunMode

    from revlight.app import CONFIG_MODULE, CONFIG_NAME, VERSION_BASE

    # Hydra's own loader over the app's search path, apart from Hydra's global state (which
    # the app holds while it runs this task)
    version.setbase(VERSION_BASE)
    loader = ConfigLoaderImpl(config_search_path=create_config_search_path(f"pkg://{CONFIG_MODULE}"))
    try:
        overrides = [f"{group}={option}", *([f"debug={debug}"] if debug else [])]
        cfg = loader.load_configuration(CONFIG_NAME, overrides, RunMode.RUN, from_shell=False)
    except HydraException as exc:
        options = loader.get_group_options(group)
        if option not in options:
            raise ValueError(f"no {group} config '{option}'; there are: {', '.join(options)}") from exc
        raise ValueError(f"{group}={option}: {exc}") from exc
    return OmegaConf.to_container(OmegaConf.select(cfg, group.replace("/", ".")), resolve=False)


def stage_config(cfg: DictConfig, stage: str, settings: dict[str, Any]) -> DictConfig:
    """The config a stage's task runs with (before its inputs and output_dir are set): the
    pipeline's, its task settings, the stage's table row (``data_from``, ``train_frames``,
    ``choices``) and ``settings`` (its part of ``task.settings``)."""
    row = STAGES[stage]
    debug = cfg.get("debug_mode")
    node = OmegaConf.to_container(cfg, resolve=False)
    node.pop("hydra", None)
    node["task"] = compose_option("task", row.task, debug)
    settings = dict(settings or {})
    if row.data_from and cfg.get(row.data_from):
        node["data"] = compose_option("data", str(cfg[row.data_from]), debug)
        settings.pop("data", None)
    frames = OmegaConf.select(cfg, "schedule.train_frames")
    if row.train_frames and frames is not None and node["data"].get("limit") is None:
        node["data"]["limit"] = int(frames)  # the schedule's share of the training split
    for key in row.clears:
        node[key] = None
    out = OmegaConf.create(node)
    if settings:
        OmegaConf.set_struct(out, False)
        out = OmegaConf.merge(out, settings)
    for choice in row.choices:
        if holds(choice.when, cfg.task, out):
            out[choice.group] = compose_option(choice.group, choice.option, debug)
    return out


def stage_key(stage_cfg: DictConfig, stage: str, upstream: dict[str, str],
              groups: tuple[str, ...] = ()) -> str:
    """A short hash of what the stage reads: its task settings, the keys it reads (its row's
    ``reads`` and ``groups``), and the keys of the stages it reads from."""
    resolved = OmegaConf.to_container(stage_cfg, resolve=True)
    reads = {k: resolved.get(k) for k in (*STAGES[stage].reads, *groups)}
    if isinstance(reads.get("data"), dict):
        # The scale reaches a stage through the components' configs and the schedule through
        # its settings (trainer, task, data.limit), both hashed resolved.
        reads["data"] = {k: v for k, v in reads["data"].items() if k != "scale"}
    reads["task"] = resolved["task"]
    blob = json.dumps({"stage": stage, "reads": reads, "upstream": upstream}, sort_keys=True,
                      default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:10]


def wire(cfg: DictConfig, stages: list[str]) -> tuple[dict[str, DictConfig], dict[str, list[Input]]]:
    """Each stage's config and the inputs wired to it, from the table.

    Later stages come first: an input that reads a switched output (``proxies_right``) turns
    the switch on in the stage that writes it, where it may make a condition of that stage's
    own inputs hold (distill's right view reads the right-view proxies).

    Raises:
        ValueError: an input from a stage that is not in ``stages``.
    """
    settings = OmegaConf.to_container(cfg.task.get("settings") or {}, resolve=False)
    configs = {s: stage_config(cfg, s, settings.get(s) or {}) for s in stages}
    wired: dict[str, list[Input]] = {}
    for stage in reversed(stages):
        wired[stage] = [i for i in STAGES[stage].inputs if holds(i.when, cfg.task, configs[stage])]
        for given in wired[stage]:
            if given.stage not in configs:
                raise ValueError(f"pipeline stage '{stage}' needs the '{given.stage}' stage "
                                 f"before it; add it to task.stages")
            switch = STAGES[given.stage].output(given.output).switch
            if switch is not None:
                OmegaConf.update(configs[given.stage], switch, True, force_add=True)
    return configs, wired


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
    configs, wired = wire(cfg, stages)
    for stage in stages:
        if STAGES[stage].needs_gt:
            require_ground_truth(cfg, stage, configs[stage])
    keys: dict[str, str] = {}
    folders: dict[str, Path] = {}
    results: dict[str, Any] = {}
    for stage in stages:
        row, scfg = STAGES[stage], configs[stage]
        for key in {given.key for given in row.inputs}:
            OmegaConf.update(scfg, key, None, force_add=True)  # unwired inputs: none
        upstream: dict[str, str] = {}
        for given in wired[stage]:
            upstream[given.stage] = keys[given.stage]
            OmegaConf.update(scfg, given.key, str(folders[given.stage] / given.output),
                             force_add=True)
        groups = tuple(c.group for c in row.choices if holds(c.when, cfg.task, scfg))
        key = stage_key(scfg, stage, upstream, groups)
        folder = cache / f"{stage}-{key}"
        keys[stage], folders[stage] = key, folder
        scfg.output_dir = str(folder)
        with _locked(cache / ".locks" / f"{stage}-{key}"):
            results[stage] = _run_stage(run, scfg, stage, key, folder, upstream)
    if _rank() != 0:
        return None
    atomic_write_text(out / "stages.json", json.dumps(
        {s: {"folder": str(folders[s]), "key": keys[s]} for s in stages}, indent=2) + "\n")
    final = next((results[s] for s in reversed(stages) if STAGES[s].scored
                  and isinstance(results.get(s), dict) and "all" in results[s]), None)
    if final is not None:
        table = metrics_table(final)
        summary = stage_summary(results, stages)
        if summary:
            table = f"{table}\n\nWhat each stage achieved:\n\n{summary}"
        write_metrics(out, final, table)
        name = cfg.get("experiment_name") or "pipeline"
        print(f"\n{name}: {' -> '.join(stages)} in {out}\n\n{table}")
    return {"stages": {s: str(folders[s]) for s in stages}, "metrics": final}


def require_ground_truth(cfg: DictConfig, stage: str, stage_cfg: DictConfig) -> None:
    """Stop, in one line naming it, where the data a stage scores has no ground truth.

    Raises:
        DataError: the stage's dataset has no frame, or its first frame no ground truth.
    """
    from revlight.data.io import DataError
    from revlight.data.module import dataset_from_config

    dataset = dataset_from_config(stage_cfg.data)
    if len(dataset) and "gt" in dataset[0]:
        return
    named = STAGES[stage].data_from and cfg.get(STAGES[stage].data_from)
    source = f"{STAGES[stage].data_from}={named}" if named else f"data={dataset.name}"
    raise DataError(dataset.root, f"{source} (split '{dataset.split}') has no ground truth, which the "
                                  f"pipeline's {stage} stage scores against (Table 1): choose "
                                  f"a split with ground truth, e.g. test_data=kitti2015 "
                                  f"(its training frames)")


def stage_summary(results: dict[str, Any], stages: list[str]) -> str:
    """A markdown table of the scored stages' Noc density, D1 and EPE (and All D1): the
    proxies and consensus the network learnt from beside its own score; empty when no stage
    was scored (a split without ground truth)."""
    rows = []
    for stage in stages:
        result, name = results.get(stage), STAGES[stage].scored
        if name and isinstance(result, dict) and "noc" in result:
            noc, all_ = result["noc"], result.get("all", {})
            cells = [noc.get("density"), noc.get("d1"), noc.get("epe"), all_.get("d1")]
            rows.append([name, *("-" if v is None else f"{float(v):.2f}" for v in cells)])
    if not rows:
        return ""
    return markdown_table(["stage", "density Noc (%)", "D1 Noc (%)", "EPE Noc (px)",
                           "D1 All (%)"], rows, "lrrrr")


def _run_stage(run: Any, scfg: DictConfig, stage: str, key: str, folder: Path,
               upstream: dict[str, str]) -> Any:
    """The stage's result: read from its finished folder, or computed there."""
    marker = folder / STAGE_FILE
    done = json.loads(marker.read_text()) if marker.is_file() else {}
    if done.get("key") == key:
        log.info("pipeline: %s is done (%s), reused", stage, folder)
        return done.get("result")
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
