"""Every option of every config group composes, and names something that exists."""

from __future__ import annotations

import inspect
from pathlib import Path

import pytest
from omegaconf import OmegaConf

import revlight
from revlight import plugins
from revlight.loggers import build_logger
from revlight.registry import KINDS, check_arguments, registry

CONF = Path(__file__).resolve().parents[1] / "conf"
NOT_KINDS = {"trainer", "logger", "experiment", "data"}


def config_options() -> list[tuple[str, str]]:
    """(group, option) for every yaml in revlight's conf/ and in every plugin's conf/."""
    roots = [CONF] + [conf for _, conf in plugins.conf_dirs()]
    options = set()
    for root in roots:
        for path in root.glob("*/**/*.yaml"):
            group = path.parent.relative_to(root).as_posix()
            if group.startswith("hydra/"):  # Hydra's own groups (launchers): test_sweeps.py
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
    override = f"+{group}={option}" if group == "experiment" else f"{group}={option}"
    cfg = revlight.compose([override, f"output_dir={tmp_path}"])
    if group == "experiment":  # a global delta: it names itself and runs the pipeline
        assert cfg.experiment_name == option and cfg.task.name == "pipeline"
        OmegaConf.to_container(cfg, resolve=True)
        return
    node = OmegaConf.select(cfg, group.replace("/", "."))
    assert node is not None
    OmegaConf.to_container(cfg, resolve=True)  # every interpolation resolves
    if group in KINDS:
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
        build_logger(node, str(tmp_path))
    elif group == "data":
        # The dataset's arguments are its constructor's, and the loader's are the
        # DataModule's; nothing is read (the data need not be there).
        from revlight.data.module import LOADER_KEYS, StereoDataModule

        params = OmegaConf.to_container(node, resolve=True)
        name = params.pop("name")
        for key in LOADER_KEYS:
            params.pop(key, None)
        check_arguments(registry("dataset").get(name), params, f"dataset '{name}'")
        StereoDataModule(node, flip="stereo")


def test_default_config_runs_list(tmp_path):
    cfg = revlight.compose([f"output_dir={tmp_path}"])
    assert cfg.task.name == "list" and cfg.filter.name == "wild" and cfg.matcher.name == "bm"
    assert cfg.seed == 0 and cfg.output_dir == str(tmp_path)


def test_unknown_logger_type_is_named():
    with pytest.raises(ValueError, match="unknown logger type 'wandb'; known: csv, none"):
        build_logger({"type": "wandb"}, ".")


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
