"""The configs compose from bases: conf/base/experiment.yaml under every experiment,
conf/base/data.yaml under every dataset, conf/consensus/arc.yaml under the other presets, and
the schedule group that each dataset config picks; each composes to the values it had."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

import revlight

CONF = Path(__file__).resolve().parents[2] / "conf"
EXPERIMENTS = sorted(p.stem for p in (CONF / "experiment").glob("*.yaml"))
DATA = sorted(p.stem for p in (CONF / "data").glob("*.yaml"))


def own_keys(path: Path) -> dict:
    """What a config file sets itself, its defaults list left out."""
    node = OmegaConf.to_container(OmegaConf.load(path))
    node.pop("defaults", None)
    return node


def with_hydra(overrides: list[str]):
    """The composed config with its ``hydra`` node (the run folder)."""
    from hydra import compose

    from revlight._hydra import composing

    with composing():  # revlight's search path and run-folder resolvers, as the app has them
        return compose(config_name="config", overrides=overrides, return_hydra_config=True)


# --- experiments ---------------------------------------------------------------------------

def test_the_experiment_base_is_no_experiment():
    assert not (CONF / "experiment" / "base.yaml").exists()
    assert "experiment" not in {p.stem for p in (CONF / "experiment").glob("*.yaml")}
    text = (CONF / "base" / "experiment.yaml").read_text()
    assert text.startswith("# @package _global_\n")
    assert "override /task: pipeline" in text and "outputs/experiments/${experiment_name}" in text


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_an_experiment_holds_its_recipe_and_pulls_in_the_base(experiment):
    path = CONF / "experiment" / f"{experiment}.yaml"
    lines = path.read_text().splitlines()
    assert lines[0] == "# @package _global_"
    assert lines[1].startswith("# Table ")  # the paper's table and row
    raw = OmegaConf.load(path)
    defaults = list(raw.defaults)
    # the base first, or another experiment that has it (the cross-dataset variants of Tables 4 and 7)
    assert defaults[0] == "/base/experiment" or (CONF / "experiment" / f"{defaults[0]}.yaml").is_file()
    assert "hydra" not in raw and "override /task" not in path.read_text()
    assert raw.experiment_name == experiment
    cfg = with_hydra([f"+experiment={experiment}"])
    assert cfg.task.name == "pipeline" and cfg.experiment_name == experiment
    assert cfg.hydra.run.dir == f"outputs/experiments/{experiment}"


def test_the_command_line_still_wins_over_the_base():
    cfg = with_hydra(["+experiment=psmnet_mcn_bmw", "task=distill", "hydra.run.dir=elsewhere"])
    assert cfg.task.name == "distill" and cfg.hydra.run.dir == "elsewhere"


def test_help_lists_the_experiments_and_the_bases_apart(tmp_path):
    done = subprocess.run([sys.executable, "-m", "revlight", "--help"], capture_output=True,
                          text=True, timeout=120, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    listing = done.stdout.split("== Configuration groups ==")[1].split("== Config ==")[0]
    groups = dict(line.split(": ", 1) for line in listing.splitlines() if ": " in line)
    assert groups["experiment"].split(", ") == EXPERIMENTS
    assert groups["schedule"] == "kitti_raw, paper, synth"
    assert groups["base"] == "data, experiment, raftstereo"  # raftstereo: its official training


# --- consensus presets --------------------------------------------------------------------

_GAMMA = "${oc.select:data.scale.gamma,3.0}"
_SHARED = {"name": "mean_variance", "p": 0.05, "flip_p": 0.5, "balanced_flip": True,
           "colour_p": 1.0, "colour": "frame", "batch": 10, "multiple": 64,
           "size": "${oc.select:data.mcn_size,null}"}
#: Every preset's values (conf/consensus/*.yaml, whole): the authors' N/2 plain and N/2
#: mirrored draws, at the dataset's MCN size.
PRESETS = {
    "arc": {**_SHARED, "n": 50, "gamma": _GAMMA, "random_sampling": True, "augment": True},
    "rc": {**_SHARED, "n": 50, "gamma": _GAMMA, "random_sampling": True, "augment": False},
    "ac": {**_SHARED, "n": 50, "gamma": _GAMMA, "random_sampling": False, "augment": True},
    "r": {**_SHARED, "n": 1, "gamma": None, "random_sampling": True, "augment": False},
    "plain": {**_SHARED, "n": 1, "gamma": None, "random_sampling": False, "augment": False},
}


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_a_consensus_preset_composes_to_its_values(preset):
    cfg = revlight.compose([f"consensus={preset}"])
    assert OmegaConf.to_container(cfg.consensus, resolve=False) == PRESETS[preset]
    assert sorted(p.stem for p in (CONF / "consensus").glob("*.yaml")) == sorted(PRESETS)


@pytest.mark.parametrize("preset", sorted(set(PRESETS) - {"arc"}))
def test_a_consensus_preset_is_arc_and_what_differs(preset):
    path = CONF / "consensus" / f"{preset}.yaml"
    assert list(OmegaConf.load(path).defaults) == ["arc", "_self_"]
    differs = {k: v for k, v in PRESETS[preset].items() if PRESETS["arc"][k] != v}
    assert own_keys(path) == differs


def test_the_default_preset_comments_every_key():
    lines = [line for line in (CONF / "consensus" / "arc.yaml").read_text().splitlines()
             if line and not line.startswith("#")]
    assert len(lines) == len(PRESETS["arc"]) and all(" # " in line for line in lines)


# --- data configs and their loader ---------------------------------------------------------

BASE_LOADER = {"batch_size": 2, "num_workers": 2, "crop": [256, 512], "flip_p": 0.5,
               "colour_p": 0.5}
#: What each dataset sets of the shared keys, where it differs from conf/base/data.yaml.
DIFFERS = {"synth": {"max_disp": 64, "loader": {"crop": [128, 384]}},
           "eth3d": {"max_disp": 64}}


#: Data configs that are another split of a dataset config: the split alone differs.
VARIANTS = {"drivingstereo_train": ("drivingstereo", "train")}


@pytest.mark.parametrize("data", sorted(VARIANTS))
def test_a_split_variant_is_its_dataset_at_another_split(data):
    dataset, split = VARIANTS[data]
    path = CONF / "data" / f"{data}.yaml"
    assert list(OmegaConf.load(path).defaults) == [dataset, "_self_"]
    assert own_keys(path) == {"split": split}
    variant = OmegaConf.to_container(revlight.compose([f"data={data}"]).data, resolve=False)
    base = OmegaConf.to_container(revlight.compose([f"data={dataset}"]).data, resolve=False)
    assert variant == {**base, "split": split}


@pytest.mark.parametrize("data", sorted(set(DATA) - set(VARIANTS)))
def test_a_data_config_overrides_only_what_differs_from_the_base(data):
    path = CONF / "data" / f"{data}.yaml"
    defaults = list(OmegaConf.load(path).defaults)
    assert defaults[0] == "/base/data@_here_" and defaults[-1] == "_self_"
    own = own_keys(path)
    shared = {k: own[k] for k in ("val_split", "limit", "max_disp", "loader") if k in own}
    assert shared == DIFFERS.get(data, {})
    composed = OmegaConf.to_container(revlight.compose([f"data={data}"]).data, resolve=False)
    assert composed["loader"] == {**BASE_LOADER, **DIFFERS.get(data, {}).get("loader", {})}
    assert composed["max_disp"] == DIFFERS.get(data, {}).get("max_disp", 192)
    assert composed["val_split"] is None and composed["limit"] is None
    assert composed["name"] == data and "schedule" not in composed
    assert list(composed)[:3] == ["name", "root", "split"]


def test_the_loader_is_still_overridden_under_data_loader():
    cfg = revlight.compose(["data=kitti2015", "data.loader.crop=[64,128]", "data.loader.batch_size=4"])
    assert cfg.data.loader.crop == [64, 128] and cfg.data.loader.batch_size == 4


# --- the schedule group ---------------------------------------------------------------------

#: The schedules: the paper's protocol as the authors' code runs it (mono/main.py's MCN
#: defaults: 300,000 steps, p = 0.05), and the pipeline's fallback where a dataset gives none.
PAPER = {"train_frames": None, "mcn_steps": 300000, "mcn_epochs": -1, "mcn_crop": None,
         "mcn_width": 1.0,
         "mcn_p": 0.05, "mcn_lr": 1.0e-4, "stereo_steps": -1, "stereo_epochs": 11,
         "stereo_crop": None, "stereo_milestones": [8], "test_split": "testing"}
SCHEDULES = {
    "paper": PAPER,
    "synth": {**PAPER, "train_frames": 40, "mcn_steps": 2000, "mcn_epochs": -1,
              "mcn_crop": [128, 192], "mcn_width": 0.25,
              "mcn_p": 0.05, "mcn_lr": 0.001, "stereo_steps": 800, "stereo_epochs": 40,
              "stereo_crop": [64, 192], "stereo_milestones": [1000000], "test_split": "testing"},
    "kitti_raw": {**PAPER, "mcn_width": 1.0, "stereo_epochs": 11,
                  "stereo_milestones": [8], "stereo_crop": [192, 640]},
}


@pytest.mark.parametrize("schedule", sorted(SCHEDULES))
def test_a_schedule_composes_to_its_values(schedule):
    cfg = revlight.compose([f"schedule={schedule}"])
    assert OmegaConf.to_container(cfg.schedule, resolve=True) == SCHEDULES[schedule]


@pytest.mark.parametrize(("data", "schedule"), [
    ("synth", "synth"), ("kitti_raw", "kitti_raw"), ("kitti2015", "paper"), ("kitti2012", "paper"),
    ("middlebury", "paper"), ("eth3d", "paper"), ("drivingstereo", "paper"),
    ("drivingstereo_train", "paper"), ("folder", "paper")])
def test_the_data_config_picks_its_schedule(data, schedule):
    assert set(DATA) == {"synth", "kitti_raw", "kitti2015", "kitti2012", "middlebury", "eth3d",
                         "drivingstereo", "drivingstereo_train", "folder"}
    cfg = with_hydra([f"data={data}"])
    assert cfg.hydra.runtime.choices.schedule == schedule
    assert OmegaConf.to_container(cfg.schedule, resolve=True) == SCHEDULES[schedule]
    experiment = revlight.compose(["+experiment=psmnet_mcn_bmw", f"data={data}"])
    assert OmegaConf.to_container(experiment.schedule, resolve=True) == SCHEDULES[schedule]


def test_the_command_line_picks_another_schedule_and_sets_its_keys():
    cfg = revlight.compose(["data=synth", "schedule=paper", "schedule.mcn_steps=5"])
    assert cfg.schedule == {**PAPER, "mcn_steps": 5}
    cfg = revlight.compose(["task=pipeline", "schedule.stereo_steps=7", "schedule.train_frames=null"])
    settings = OmegaConf.to_container(cfg.task.settings, resolve=True)
    assert settings["train_stereo"]["trainer"]["max_steps"] == 7
    assert settings["train_mcn"]["trainer"]["max_steps"] == 2000  # synth's
    assert settings["train_mcn"]["task"]["crop"] == [128, 192]
