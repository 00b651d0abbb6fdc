"""From an experiment's config to each stage's: the registered stages in data-flow order,
the config each stage's task runs with, and the earlier outputs wired into it."""

from __future__ import annotations

from typing import Any

from omegaconf import DictConfig, OmegaConf

from revlight.pipeline.compose import compose_option
from revlight.pipeline.contract import Input, Stage, Supervised, holds
from revlight.registry import ContractError, registry

#: The config keys a learning stage (``Stage.learns``) is given its supervision's labels in.
LABEL_KEYS = ("proxies", "task.proxies_right")


def stages() -> dict[str, Stage]:
    """The registered stages, revlight's and the plugins', by increasing ``order``.

    Raises:
        ContractError: a registered stage is not a :class:`Stage`.
    """
    kind = registry("stage")
    found = {}
    for name in kind.available():
        stage = kind.get(name)
        if not kind.contract.check(stage):
            entry = kind.describe(name)
            raise ContractError(f"stage '{name}' from {entry.provider} ({entry.module}) is "
                                f"{type(stage).__name__}, not {kind.contract.expected}")
        found[name] = stage
    return dict(sorted(found.items(), key=lambda item: (item[1].order, item[0])))


def supervisions(table: dict[str, Stage]) -> dict[str, str | None]:
    """Every supervision a learning stage can have: name -> the stage whose labels it is
    (None: a choice of a config group option, such as ``lidar`` or ``photo``)."""
    found: dict[str, str | None] = {}
    for name, stage in table.items():
        if stage.labels is not None:
            found[stage.labels.name] = name
    for stage in table.values():
        if stage.learns:
            for choice in stage.choices:
                if isinstance(choice.when, Supervised):
                    found.update({n: None for n in choice.when.names if n not in found})
    return found


def inputs_of(table: dict[str, Stage], stage: str, supervision: str) -> tuple[Input, ...]:
    """A stage's inputs: its own, and for a learning stage the labels of ``supervision``
    (where a stage writes them)."""
    row = table[stage]
    given = list(row.inputs)
    supplier = supervisions(table).get(supervision) if row.learns else None
    if supplier is not None:
        labels = table[supplier].labels
        given.append(Input(LABEL_KEYS[0], supplier, labels.left))
        if labels.right is not None:
            given.append(Input(LABEL_KEYS[1], supplier, labels.right))
    return tuple(given)


def input_keys(table: dict[str, Stage], stage: str) -> set[str]:
    """The config keys a stage may be given inputs in (null where none is wired)."""
    return {given.key for given in table[stage].inputs} | (
        set(LABEL_KEYS) if table[stage].learns else set())


def stage_config(cfg: DictConfig, stage: str, settings: dict[str, Any],
                 table: dict[str, Stage] | None = None) -> DictConfig:
    """The config a stage's task runs with (before its inputs and output_dir are set): the
    pipeline's, its task settings, the stage's row (``data_from``, ``train_frames``,
    ``choices``) and ``settings`` (its part of ``task.settings``)."""
    row = (table or stages())[stage]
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


def wire(cfg: DictConfig, names: list[str], table: dict[str, Stage] | None = None,
         ) -> tuple[dict[str, DictConfig], dict[str, list[Input]]]:
    """Each stage's config and the inputs wired to it.

    Later stages come first: an input that reads a switched output (``proxies_right``) turns
    the switch on in the stage that writes it, where it may make a condition of that stage's
    own inputs hold (distill's right view reads the right-view proxies).

    Raises:
        ValueError: an input from a stage that is not in ``names``, or from a stage that
            does not come before it.
    """
    table = table or stages()
    settings = OmegaConf.to_container(cfg.task.get("settings") or {}, resolve=False)
    supervision = str(cfg.task.get("supervision"))
    configs = {s: stage_config(cfg, s, settings.get(s) or {}, table) for s in names}
    wired: dict[str, list[Input]] = {}
    for stage in reversed(names):
        given_all = inputs_of(table, stage, supervision)
        wired[stage] = [i for i in given_all if holds(i.when, cfg.task, configs[stage])]
        for given in wired[stage]:
            if given.stage not in configs:
                raise ValueError(f"pipeline stage '{stage}' needs the '{given.stage}' stage "
                                 f"before it; add it to task.stages")
            if table[given.stage].order >= table[stage].order:
                raise ValueError(f"pipeline stage '{stage}' (order {table[stage].order}) reads "
                                 f"'{given.stage}' (order {table[given.stage].order}), which "
                                 f"does not come before it")
            switch = table[given.stage].output(given.output).switch
            if switch is not None:
                OmegaConf.update(configs[given.stage], switch, True, force_add=True)
    return configs, wired
