"""Every option of every config group composes, and names something that exists."""

from __future__ import annotations

import inspect
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf

import revlight
from revlight import plugins
from revlight.loggers import build_logger
from revlight.registry import KINDS, check_arguments, registry

CONF = Path(__file__).resolve().parents[2] / "conf"
NOT_KINDS = {"trainer", "logger", "experiment", "recipe", "data", "callbacks", "optimizer",
             "scheduler", "schedule"}
#: Folders of conf/ that hold what a group's options share, not options (tests/conf/test_bases.py).
BASES = {"base"}


def config_options() -> list[tuple[str, str]]:
    """(group, option) for every yaml in revlight's conf/ and in every plugin's conf/."""
    roots = [CONF] + [conf for _, conf in plugins.conf_dirs()]
    options = set()
    for root in roots:
        for path in root.glob("*/**/*.yaml"):
            group = path.parent.relative_to(root).as_posix()
            if group.startswith("hydra/"):  # Hydra's own groups (launchers): test_sweeps.py
                continue
            if group.split("/")[0] in BASES:
                continue
            options.add((group, path.stem))
    return sorted(options)


OPTIONS = config_options()


def test_groups_cover_the_registry_kinds():
    groups = {group for group, _ in OPTIONS}
    assert {"task", "trainer", "logger", "filter", "matcher"} <= groups
    assert ("matcher", "opencv_sgbm") in OPTIONS  # from the plugin's conf/


@pytest.mark.parametrize(("group", "option"), OPTIONS, ids=[f"{g}={o}" for g, o in OPTIONS])
def test_option_composes_and_names_a_component(group, option, tmp_path):
    if group == "debug/data":  # debug=<mode>'s part for data=<dataset>, chosen by both
        mode, dataset = option.split("_", 1)
        cfg = revlight.compose([f"debug={mode}", f"data={dataset}", f"output_dir={tmp_path}"])
        part = OmegaConf.load(CONF / "debug" / "data" / f"{option}.yaml")
        assert {k: cfg.data[k] for k in part if k != "root"} == {k: v for k, v in part.items()
                                                                   if k != "root"}
        OmegaConf.to_container(cfg, resolve=True)
        return
    if group == "debug/backbone":  # debug=<mode>'s part for backbone=<network>, chosen by both
        mode, network = option.split("_", 1)
        cfg = revlight.compose([f"debug={mode}", f"backbone={network}", f"output_dir={tmp_path}"])
        part = OmegaConf.load(CONF / "debug" / "backbone" / f"{option}.yaml")
        assert {k: cfg.backbone[k] for k in part} == dict(part)
        OmegaConf.to_container(cfg, resolve=True)
        return
    if group == "training":  # a network's own <part> (<network>_<part>), its part=default's choice
        network, part = option.rsplit("_", 1)
        (entry,) = OmegaConf.load(CONF / "training" / f"{option}.yaml").defaults
        target = entry.split("/")[2].split("@")[0]  # /<part>/<target>@_here_
        cfg = revlight.compose([f"backbone={network}", f"output_dir={tmp_path}"])
        named = revlight.compose([f"backbone={network}", f"{part}={target}",
                                  f"output_dir={tmp_path}"])
        node = OmegaConf.to_container(cfg[part], resolve=True)
        assert node == {**node, **OmegaConf.to_container(named[part], resolve=True)}
        if part == "loss":  # the default's keys beside the network's own are its arguments too
            params = dict(node)
            check_arguments(registry("loss").get(params.pop("name")), params, "loss")
        return
    override = f"+{group}={option}" if group in ("experiment", "recipe") else f"{group}={option}"
    cfg = revlight.compose([override, f"output_dir={tmp_path}"])
    if group == "recipe":  # a global delta of an experiment: the stages and what they learn
        assert cfg.task.stages and cfg.task.supervision in ("proxies", "consensus", "lidar",
                                                            "photo")
        OmegaConf.to_container(cfg, resolve=True)
        return
    if group == "experiment":  # a global delta: it names itself and runs the pipeline
        assert cfg.experiment_name == option and cfg.task.name == "pipeline"
        OmegaConf.to_container(cfg, resolve=True)
        return
    if group == "debug":  # a global delta too: it names itself and shrinks the runs
        assert cfg.debug_mode == option and cfg.trainer.max_steps == 1
        OmegaConf.to_container(cfg, resolve=True)
        return
    node = OmegaConf.select(cfg, group.replace("/", "."))
    assert node is not None
    OmegaConf.to_container(cfg, resolve=True)  # every interpolation resolves
    if group in KINDS and group != "logger":  # a logger is built for a run's folder
        params = OmegaConf.to_container(node, resolve=True)
        name = params.pop("name")
        assert name in revlight.available(group)
        factory = registry(group).get(name)
        if group == "task":
            inspect.signature(factory).bind(cfg)  # a task takes the composed config
        else:
            check_arguments(factory, params, f"{group} '{name}'")
            revlight.build(group, name, **params)
    elif group == "trainer":
        from lightning import Trainer

        accepted = set(inspect.signature(Trainer.__init__).parameters)
        assert set(node) <= accepted, set(node) - accepted
    elif group == "logger":
        import importlib.util

        from revlight.loggers import MissingPackageError, logger_specs

        (spec,) = logger_specs(node)  # the option's settings sit under its name
        assert list(node) == [option] and spec["name"] == option
        assert spec["name"] in revlight.available("logger")
        if option in ("wandb", "mlflow") and importlib.util.find_spec(option) is None:
            with pytest.raises(MissingPackageError, match=f"revlight\\[{option}\\]"):
                build_logger(node, str(tmp_path))
        else:
            build_logger(node, str(tmp_path))
    elif group == "optimizer":
        from revlight.optim import build_optimizer

        build_optimizer([torch.nn.Parameter(torch.zeros(1))],
                        OmegaConf.to_container(node, resolve=True), 1e-4)
    elif group == "scheduler":
        from revlight.optim import build_scheduler

        optimizer = torch.optim.Adam([torch.nn.Parameter(torch.zeros(1))], lr=1e-4)
        build_scheduler(optimizer, OmegaConf.to_container(node, resolve=True), milestones=[1],
                        factor=0.5, milestone_interval="step", total_steps=10)
    elif group == "callbacks":
        from revlight.callbacks import build_callbacks

        built = build_callbacks(node, tmp_path, 10, validates=True, has_logger=True)
        assert len(built) >= 2  # the progress bar and last.ckpt at least
    elif group == "schedule":  # every option is a whole schedule, of the keys the pipeline reads
        assert set(node) == set(revlight.compose(["schedule=paper"]).schedule)
    elif group == "data":
        # Every key is the dataset's (its constructor's arguments, or its facts) or the
        # DataModule's (loader, val_split); nothing is read (the data need not be there).
        from revlight.data.datasets.base import StereoDataset
        from revlight.data.module import DATA_MODULE_KEYS, StereoDataModule, dataset_arguments

        name, params, facts = dataset_arguments(node)
        check_arguments(registry("dataset").get(name), params, f"dataset '{name}'")
        assert set(facts) <= set(StereoDataset.FACTS)
        assert set(node) <= {"name", *params, *facts, *DATA_MODULE_KEYS}
        StereoDataModule(node, flip="stereo")


def test_default_config_runs_list(tmp_path):
    cfg = revlight.compose([f"output_dir={tmp_path}"])
    assert cfg.task.name == "list" and cfg.filter.name == "wild" and cfg.matcher.name == "bm"
    assert cfg.seed == 0 and cfg.output_dir == str(tmp_path)


def test_unknown_logger_is_named():
    with pytest.raises(revlight.RegistryError, match="no logger 'comet'; registered: csv, mlflow"):
        build_logger({"name": "comet"}, ".")


def test_every_package_is_listed_in_pyproject():
    import tomllib

    root = CONF.parent
    listed = set(tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"][
        "packages"])
    on_disk = {
        ".".join(p.parent.relative_to(root).parts)
        for p in (root / "revlight").rglob("__init__.py")
    }
    assert on_disk - listed == set(), "add these packages to pyproject.toml"


#: KITTI's width and the constants the authors set at it (WILD's windows, the consensus's gamma).
KITTI_WIDTH = 1242
KITTI_CONSTANTS = {"wild_window": 11, "apkr_window": 25, "gamma": 3.0}


def _odd_at_least(x: float) -> int:
    side = int(-(-x // 1))  # ceiling
    return side if side % 2 else side + 1


def test_synth_carries_the_method_constants_scaled_to_its_width():
    """conf/data/synth.yaml's scale block follows the rules docs/data.md states: windows in
    proportion to the width, rounded up to an odd side; gamma as at KITTI (chosen by
    measurement: the variance threshold acts against D1's 3 px, which is not scaled)."""
    cfg = revlight.compose(["task=distill", "data=synth", "consensus=arc", "filter=wild"])
    ratio = cfg.data.width / KITTI_WIDTH
    assert cfg.data.scale.wild_window == _odd_at_least(KITTI_CONSTANTS["wild_window"] * ratio)
    assert cfg.data.scale.apkr_window == _odd_at_least(KITTI_CONSTANTS["apkr_window"] * ratio)
    assert cfg.data.scale.gamma == KITTI_CONSTANTS["gamma"]
    # and the components read them
    for key in ("med_window", "da_window", "ds_window"):
        assert cfg.filter[key] == cfg.data.scale.wild_window
    assert cfg.filter.apkr_window == cfg.data.scale.apkr_window
    assert cfg.consensus.gamma == cfg.data.scale.gamma
    wild = revlight.build("filter", "wild", **{k: v for k, v in cfg.filter.items() if k != "name"})
    assert (wild.da_window, wild.apkr_window) == (cfg.data.scale.wild_window, cfg.data.scale.apkr_window)


@pytest.mark.parametrize("data", ["kitti2015", "kitti_raw", "middlebury"])
def test_other_datasets_keep_kittis_constants(data):
    cfg = revlight.compose(["task=distill", f"data={data}", "consensus=arc", "filter=wild"])
    assert (cfg.filter.da_window, cfg.filter.ds_window, cfg.filter.med_window) == (11, 11, 11)
    assert cfg.filter.apkr_window == 25 and cfg.consensus.gamma == 3.0


def test_explicit_settings_override_the_dataset_scale():
    cfg = revlight.compose(["task=distill", "data=synth", "consensus=arc", "filter=wild",
                            "filter.da_window=7", "consensus.gamma=2.5", "data.scale.wild_window=3",
                            "data.scale.gamma=1.0"])
    assert cfg.filter.da_window == 7 and cfg.filter.ds_window == 3 and cfg.consensus.gamma == 2.5
    scaled = revlight.compose(["task=distill", "data=synth", "consensus=rc", "data.scale.gamma=1.0"])
    assert scaled.consensus.gamma == 1.0
    # presets without a threshold stay without one
    assert revlight.compose(["task=distill", "data=synth", "consensus=r"]).consensus.gamma is None
