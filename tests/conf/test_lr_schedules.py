"""The learning-rate schedules the default configs give both trainings: the MCN's rate steps
at shares of its run (task.lr_shares), the stereo networks' after epochs (task.lr_milestones),
each where it stepped before the two got distinct names."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
from omegaconf import OmegaConf

import revlight
from revlight.tasks.common import container


def rates(module, steps_per_epoch: int, epochs: int, max_steps: int = -1) -> list[float]:
    """The rate of every optimiser step of a run, its scheduler stepped as Lightning steps it
    (every step, or at each epoch's end)."""
    if epochs < 0:  # no epoch limit: the steps end it
        total = max_steps
    else:
        total = epochs * steps_per_epoch if max_steps < 0 else min(max_steps, epochs * steps_per_epoch)
    module.trainer = SimpleNamespace(estimated_stepping_batches=total)
    configured = module.configure_optimizers()
    optimizer, entry = configured["optimizer"], configured["lr_scheduler"]
    seen = []
    for step in range(total):
        seen.append(optimizer.param_groups[0]["lr"])
        optimizer.step()
        if entry["interval"] == "step" or (step + 1) % steps_per_epoch == 0:
            entry["scheduler"].step()
    return seen


def changes(seen: list[float]) -> list[tuple[int, float]]:
    """(step, new rate) wherever the rate changes, after the first step's."""
    return [(k, pytest.approx(r)) for k, r in enumerate(seen) if k and r != seen[k - 1]]


def mcn(cfg):
    from revlight.completion.module import MCNModule

    t = cfg.task  # the schedule's arguments as task=train_mcn passes them
    return MCNModule(completion={**container(cfg.completion), "width": 0.25},  # any width: the schedule is the same
                     lr=float(t.lr), lr_shares=tuple(float(m) for m in t.lr_shares),
                     lr_factor=float(t.lr_factor), optimizer=container(cfg.get("optimizer")),
                     scheduler=container(cfg.get("scheduler")))


def stereo(cfg):
    from revlight.backbones.module import StereoModule

    t = cfg.task  # as task=train_stereo passes them
    return StereoModule(backbone=container(cfg.backbone), lr=float(t.lr),
                        lr_milestones=tuple(int(m) for m in t.lr_milestones),
                        lr_factor=float(t.lr_factor), optimizer=container(cfg.get("optimizer")),
                        scheduler=container(cfg.get("scheduler")))


def test_the_mcn_rate_halves_at_60_and_80_percent_of_its_steps():
    cfg = revlight.compose(["task=train_mcn"])
    assert list(cfg.task.lr_shares) == [0.6, 0.8] and "lr_milestones" not in cfg.task
    seen = rates(mcn(cfg), steps_per_epoch=100, epochs=10)
    assert seen[0] == pytest.approx(1e-4)
    assert changes(seen) == [(600, 5e-5), (800, 2.5e-5)]
    # a run cut short by its steps: the same shares of the steps it has
    assert changes(rates(mcn(cfg), steps_per_epoch=100, epochs=10, max_steps=250)) == [
        (150, 5e-5), (200, 2.5e-5)]


def test_the_stereo_rate_halves_after_epoch_8():
    cfg = revlight.compose(["task=train_stereo", "backbone=stereodepth"])
    assert list(cfg.task.lr_milestones) == [8]
    seen = rates(stereo(cfg), steps_per_epoch=100, epochs=11)
    assert seen[0] == pytest.approx(1e-4)
    assert changes(seen) == [(800, 5e-5)]  # the ninth epoch's first step


@pytest.mark.parametrize(("data", "mcn_changes", "stereo_changes"), [
    # the paper's protocol: the MCN's steps end it (300,000 in the authors' code; 500 here,
    # schedule.mcn_steps=500), 11 stereo epochs (here 50 steps each)
    ("kitti_raw", [(300, 5e-5), (400, 2.5e-5)], [(400, 5e-5)]),
    ("kitti2015", [(300, 5e-5), (400, 2.5e-5)], [(400, 5e-5)]),
    # the CPU schedule: the MCN's 2000 steps end it (no epoch limit), at rate 1e-3, halved
    # at 0.6 and 0.8 of them; no stereo step in 800 steps
    ("synth", [(1200, 5e-4), (1600, 2.5e-4)], []),
])
def test_the_pipeline_stages_keep_the_schedules(data, mcn_changes, stereo_changes):
    from revlight.pipeline import stage_config

    shorter = [] if data == "synth" else ["schedule.mcn_steps=500"]
    cfg = revlight.compose(["+experiment=psmnet_mcn_bmw", f"data={data}", "output_dir=/tmp/unused",
                            *shorter])
    settings = OmegaConf.to_container(cfg.task.settings, resolve=False)
    per_epoch = 20 if data == "synth" else 50
    train = stage_config(cfg, "train_mcn", settings["train_mcn"])
    seen = rates(mcn(train), per_epoch, int(train.trainer.max_epochs), int(train.trainer.max_steps))
    assert changes(seen) == mcn_changes
    train = stage_config(cfg, "train_stereo", settings["train_stereo"])
    seen = rates(stereo(train), per_epoch, int(train.trainer.max_epochs), int(train.trainer.max_steps))
    assert seen[0] == pytest.approx(1e-4) and changes(seen) == stereo_changes


def test_the_paper_schedule_trains_the_mcn_300000_steps_without_an_epoch_limit():
    from revlight.pipeline import stage_config

    cfg = revlight.compose(["+experiment=psmnet_mcn_bmw", "data=kitti_raw", "output_dir=/tmp/unused"])
    settings = OmegaConf.to_container(cfg.task.settings, resolve=False)
    train = stage_config(cfg, "train_mcn", settings["train_mcn"])
    assert train.trainer.max_steps == 300000 and train.trainer.max_epochs == -1
    assert train.task.p == 0.05 and list(train.task.size) == [384, 1280]
    assert list(train.data.loader.crop) == [256, 512] and train.data.loader.batch_size == 2
