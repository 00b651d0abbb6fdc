"""What a Lightning user expects of a training (revlight/loggers.py, callbacks.py, optim.py,
tasks/trainers.py): loggers with pictures, callbacks, optimisers and schedules, fine-tuning and
resuming from any checkpoint, on tiny synthetic data."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest
import torch

import revlight
from revlight.app import run
from revlight.callbacks import build_callbacks
from revlight.data.io import DataError
from revlight.loggers import MissingPackageError, build_logger
from revlight.registry import RegistryError
from revlight.optim import build_optimizer, build_scheduler

SMALL = ["backbone=stereodepth"]  # max_disp: data.max_disp, 48 under debug=tiny


def data_overrides(root: Path, split: str = "training") -> list[str]:
    """debug=tiny (64 x 128 frames, max_disp 48) under ``root``, with 4 + 2 frames rather than
    tiny's 2 + 1: 2 steps an epoch (best checkpoint, early stopping), 2 of 4 proxies missing, a
    wrong testing frame after a right one."""
    return ["debug=tiny", f"data.root={root}", "data.n_train=4", "data.n_test=2", "data.limit=null",
            f"data.split={split}", "data.loader.batch_size=2"]


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("options")
    run(revlight.compose(["task=synth", *data_overrides(root), f"output_dir={root / 's'}"]))
    return root


def train(root: Path, out: Path, *extra: str) -> dict:
    """A Stereodepth trained on the ground truth of the tiny training split."""
    return run(revlight.compose([
        "task=train_stereo", *data_overrides(root), *SMALL, "trainer.accelerator=cpu",
        f"proxies={root / 'training' / 'disp_occ_0'}", f"output_dir={out}", *extra]))


def csv_rows(out: Path) -> list[dict[str, str]]:
    (path,) = (out / "logs").glob("version_*/metrics.csv")
    with path.open() as f:
        return list(csv.DictReader(f))


# -- loggers ----------------------------------------------------------------------------------
def test_tensorboard_event_file_holds_the_scalars_and_sample_sheets(root, tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    train(root, tmp_path, "logger=tensorboard", "trainer.max_steps=4", "task.viz_every=2",
          "trainer.log_every_n_steps=1", "task.val_split=testing")
    (events,) = (tmp_path / "logs").glob("version_0/events.out.tfevents.*")
    acc = EventAccumulator(str(events), size_guidance={"images": 0, "scalars": 0})
    acc.Reload()
    scalars = set(acc.Tags()["scalars"])
    assert {"train/loss", "val/all_d1", "val/noc_epe"} <= scalars
    assert any(tag.startswith("lr-") for tag in scalars)  # the learning-rate monitor
    assert [e.step for e in acc.Scalars("train/loss")] == [0, 1, 2, 3]
    images = acc.Images("train/sample")
    assert [e.step for e in images] == [2, 4]
    # the sheet: 2 x 2 panels of the 64 x 128 crop (image, proxy; prediction, error) over the
    # error legend (42 rows) and the colour bar (28)
    assert (images[0].width, images[0].height) == (256, 128 + 42 + 28)


def test_two_loggers_at_once_both_log_the_run(root, tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    train(root, tmp_path, "logger=[tensorboard,csv]", "trainer.max_steps=3",
          "trainer.log_every_n_steps=1", "logger.tensorboard.version=tb")
    (events,) = (tmp_path / "logs").glob("tb/events.out.tfevents.*")
    acc = EventAccumulator(str(events), size_guidance={"scalars": 0})
    acc.Reload()
    assert [e.step for e in acc.Scalars("train/loss")] == [0, 1, 2]
    rows = [r for r in csv_rows(tmp_path) if r.get("train/loss")]
    assert [int(r["step"]) for r in rows] == [0, 1, 2]
    values = [e.value for e in acc.Scalars("train/loss")]
    assert [float(r["train/loss"]) for r in rows] == pytest.approx(values, rel=1e-6)


def test_logger_settings_outside_a_logger_are_named():
    with pytest.raises(ValueError, match=r"logger settings \['version'\] belong to no logger: "
                                         r"set them under the logger's name"):
        build_logger({"csv": {"name": "csv"}, "version": 3}, ".")


@pytest.mark.parametrize("kind", ["wandb", "mlflow"])
def test_a_missing_logger_package_names_the_install_line(kind, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == kind else real(name, *a))
    with pytest.raises(MissingPackageError, match=rf"pip install 'revlight\[{kind}\]'"):
        build_logger({"name": kind}, ".")


def test_unknown_logger_lists_the_registered_ones():
    with pytest.raises(RegistryError, match="no logger 'neptune'; registered: csv, mlflow, none, "
                       "tensorboard, wandb"):
        build_logger({"name": "neptune"}, ".")


def test_the_older_type_key_still_chooses_the_logger(tmp_path):
    from lightning.pytorch.loggers import CSVLogger

    assert isinstance(build_logger({"type": "csv"}, str(tmp_path)), CSVLogger)
    assert build_logger({"type": "none"}, str(tmp_path)) is False


def test_a_missing_logger_package_is_one_line_on_the_command_line(tmp_path):
    import subprocess
    import sys

    code = ("import importlib.util, sys; real = importlib.util.find_spec; "
            "importlib.util.find_spec = lambda n, *a: None if n == 'tensorboard' else real(n, *a); "
            "sys.argv = ['revlight', 'task=train_stereo', 'backbone=stereodepth', "
            f"'logger=tensorboard', 'output_dir={tmp_path}', 'proxies={tmp_path}', "
            f"'data.root={tmp_path / 'none'}']; "
            "from revlight.app import main; main()")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={"REVLIGHT_NO_PLUGINS": "1", **__import__("os").environ})
    assert done.returncode == 1, done.stderr
    assert done.stderr.strip().splitlines()[-1].startswith("error: logger=tensorboard needs")
    assert "Traceback" not in done.stderr


# -- callbacks --------------------------------------------------------------------------------
def test_best_checkpoint_follows_the_validation_metric(root, tmp_path):
    train(root, tmp_path, "logger=csv", "trainer.max_steps=8", "task.val_split=testing",
          "task.lr=1e-3")  # 4 epochs of 2 steps, a validation after each
    scores = [float(r["val/all_d1"]) for r in csv_rows(tmp_path) if r.get("val/all_d1")]
    assert len(scores) == 4
    best = torch.load(tmp_path / "checkpoints" / "best.ckpt", weights_only=True)
    (state,) = [v for k, v in best["callbacks"].items() if "BestCheckpoint" in k]
    assert state["best_model_score"].item() == pytest.approx(min(scores), abs=1e-4)
    assert best["global_step"] == 2 * (1 + scores.index(min(scores)))
    assert (tmp_path / "checkpoints" / "last.ckpt").is_file()


def test_no_best_checkpoint_without_validation(root, tmp_path):
    train(root, tmp_path, "trainer.max_steps=2")
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == ["last.ckpt"]


def test_early_stopping_stops_when_the_metric_stalls(root, tmp_path):
    # at a zero rate nothing improves: patience 1 stops after the second validation
    result = train(root, tmp_path, "trainer.max_steps=20", "task.val_split=testing",
                   "callbacks=early_stopping", "callbacks.early_stopping.patience=1", "task.lr=0")
    assert result["steps"] == 4


def test_extra_callbacks_by_target(root, tmp_path):
    # Lightning's Timer with no time left stops the training before its first step
    timer = "{_target_: lightning.pytorch.callbacks.Timer, duration: {seconds: 0}}"
    for option in (f"+callbacks.extra.timer={timer}", f"trainer.callbacks=[{timer}]"):
        result = train(root, tmp_path / option[1:8], "trainer.max_steps=4", option)
        assert result["steps"] == 0, option
    cfg = revlight.compose(["+callbacks.extra.bad={name: x}"])
    with pytest.raises(ValueError, match="callbacks.extra.bad needs a _target_"):
        build_callbacks(cfg.callbacks, tmp_path, 10, validates=False, has_logger=False)


def test_a_callback_target_is_checked_before_anything_is_called(tmp_path):
    # a config names a function that would write a file: refused before it is called
    made = tmp_path / "made.txt"
    cfg = revlight.compose([f"+callbacks.extra.bad={{_target_: builtins.open, file: '{made}', "
                            "mode: w}"])
    with pytest.raises(ValueError, match="builtins.open is not a Lightning Callback class"):
        build_callbacks(cfg.callbacks, tmp_path, 10, validates=False, has_logger=False)
    assert not made.exists()
    # a nested _target_ in a real callback's arguments is a value, never called
    cfg = revlight.compose([
        "+callbacks.extra.timer={_target_: lightning.pytorch.callbacks.Timer, "
        f"duration: {{seconds: 5}}, verbose: {{_target_: builtins.open, file: '{made}', mode: w}}}}"])
    built = build_callbacks(cfg.callbacks, tmp_path, 10, validates=False, has_logger=False)
    assert any(type(c).__name__ == "Timer" for c in built)
    assert not made.exists()
    cfg = revlight.compose(["+callbacks.extra.bad={_target_: no.such.Module}"])
    with pytest.raises(ValueError, match="no.such.Module is not a class that can be imported"):
        build_callbacks(cfg.callbacks, tmp_path, 10, validates=False, has_logger=False)


# -- optimisers and schedules -----------------------------------------------------------------
def params() -> list[torch.nn.Parameter]:
    return [torch.nn.Parameter(torch.zeros(3))]


def test_optimizers_by_name_and_target():
    assert type(build_optimizer(params(), None, 1e-4)) is torch.optim.Adam
    for name, cls in (("adam", torch.optim.Adam), ("adamw", torch.optim.AdamW),
                      ("sgd", torch.optim.SGD)):
        cfg = revlight.compose([f"optimizer={name}"]).optimizer
        from omegaconf import OmegaConf

        opt = build_optimizer(params(), OmegaConf.to_container(cfg), 2e-3)
        assert type(opt) is cls and opt.defaults["lr"] == 2e-3
    adam = build_optimizer(params(), {"name": "adam", "betas": [0.8, 0.9]}, 1e-4)
    assert adam.defaults["betas"] == (0.8, 0.9)
    radam = build_optimizer(params(), {"_target_": "torch.optim.RAdam"}, 1e-3)
    assert type(radam) is torch.optim.RAdam
    with pytest.raises(ValueError, match="unknown optimizer 'lion'; known: adam, adamw, sgd"):
        build_optimizer(params(), {"name": "lion"}, 1e-3)
    with pytest.raises(ValueError, match="not a torch.optim.Optimizer"):
        build_optimizer(params(), {"_target_": "torch.nn.Linear"}, 1e-3)


@pytest.mark.parametrize("name", ["adam", "adamw"])
def test_adam_runs_fused_with_the_loops_numbers(name):
    """Adam and AdamW update every CPU parameter in one fused kernel, unless told otherwise,
    and follow the per-parameter loop's trajectory."""
    def trajectory(cfg: dict) -> tuple[torch.optim.Optimizer, torch.Tensor]:
        torch.manual_seed(0)
        net = torch.nn.Sequential(torch.nn.Linear(4, 8), torch.nn.ReLU(), torch.nn.Linear(8, 1))
        opt = build_optimizer(net.parameters(), cfg, 1e-2)
        x = torch.randn(16, 4, generator=torch.Generator().manual_seed(1))
        for _ in range(20):
            opt.zero_grad()
            net(x).pow(2).mean().backward()
            opt.step()
        return opt, torch.cat([p.detach().flatten() for p in net.parameters()])

    fused, weights = trajectory({"name": name, "weight_decay": 0.05})
    loop, reference = trajectory({"name": name, "weight_decay": 0.05, "fused": False})
    assert fused.defaults["fused"] is True and not loop.defaults["fused"]
    assert not build_optimizer(params(), {"name": name, "foreach": True}, 1e-3).defaults["fused"]
    torch.testing.assert_close(weights, reference, rtol=1e-5, atol=1e-6)
    assert not torch.equal(weights, trajectory({"name": name})[1])  # weight decay counted


def rates(scheduler_cfg: dict, steps: int, **kw) -> list[float]:
    opt = torch.optim.SGD(params(), lr=0.1, momentum=0.9)
    entry = build_scheduler(opt, scheduler_cfg, milestones=kw.get("milestones", [2]),
                            factor=0.5, milestone_interval="step", total_steps=steps)
    out = []
    for _ in range(steps):
        out.append(opt.param_groups[0]["lr"])
        opt.step()
        if entry is not None:
            entry["scheduler"].step()
    return out


def test_schedules():
    assert rates({"name": "multistep"}, 4) == pytest.approx([0.1, 0.1, 0.05, 0.05])
    assert rates(None, 4) == pytest.approx([0.1, 0.1, 0.05, 0.05])  # the default
    assert rates({"name": "none"}, 3) == pytest.approx([0.1] * 3)
    cosine = rates({"name": "cosine", "min_lr": 0.0}, 4)
    assert cosine == pytest.approx([0.1 * (1 + math.cos(math.pi * t / 4)) / 2 for t in range(4)])
    cycle = rates({"name": "onecycle", "pct_start": 0.5}, 10)
    assert cycle[0] == pytest.approx(0.1 / 25) and max(cycle) == pytest.approx(0.1, rel=0.05)
    assert cycle.index(max(cycle)) in (4, 5) and cycle[-1] < cycle[0]
    with pytest.raises(ValueError, match="unknown scheduler 'step'; known: multistep, cosine"):
        rates({"name": "step"}, 2)


def test_training_follows_the_chosen_optimizer_and_schedule(root, tmp_path):
    train(root, tmp_path, "logger=csv", "trainer.max_steps=4", "trainer.log_every_n_steps=1",
          "optimizer=sgd", "scheduler=cosine", "task.lr=0.01")
    logged = [float(r["lr-SGD"]) for r in csv_rows(tmp_path) if r.get("lr-SGD")]
    assert logged == pytest.approx([0.01 * (1 + math.cos(math.pi * t / 4)) / 2 for t in range(4)])
    ckpt = torch.load(tmp_path / "checkpoints" / "last.ckpt", weights_only=True)
    assert ckpt["hyper_parameters"]["optimizer"]["name"] == "sgd"
    assert "momentum" in ckpt["optimizer_states"][0]["param_groups"][0]


def test_mcn_training_takes_the_optimizer_and_schedule(root, tmp_path):
    proxies = root / "training" / "disp_occ_0"
    result = run(revlight.compose([
        "task=train_mcn", *data_overrides(root), f"proxies={proxies}",
        f"task.proxies_right={proxies}", "trainer.max_steps=2", "optimizer=adamw",
        "scheduler=none", f"output_dir={tmp_path}"]))
    assert result["steps"] == 2
    ckpt = torch.load(tmp_path / "checkpoints" / "last.ckpt", weights_only=True)
    assert ckpt["hyper_parameters"]["optimizer"]["name"] == "adamw"
    assert ckpt["lr_schedulers"] == []


# -- fine-tuning and resuming -----------------------------------------------------------------
def weights(state: dict, prefix: str = "backbone.") -> dict[str, torch.Tensor]:
    return {k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)
            and "running_" not in k and "num_batches" not in k}


def test_init_ckpt_starts_from_the_given_weights(root, tmp_path):
    first = tmp_path / "first"
    train(root, first, "trainer.max_steps=2", "task.lr=1e-3")
    start = weights(torch.load(first / "checkpoints" / "last.ckpt", weights_only=True)["state_dict"])
    # at a zero rate the weights stay those it started from
    tuned = tmp_path / "tuned"
    train(root, tuned, "trainer.max_steps=2", "task.lr=0",
          f"init_ckpt={first / 'checkpoints' / 'last.ckpt'}")
    after = weights(torch.load(tuned / "checkpoints" / "last.ckpt", weights_only=True)["state_dict"])
    assert all(torch.equal(after[k], v) for k, v in start.items())
    fresh = tmp_path / "fresh"
    train(root, fresh, "trainer.max_steps=2", "task.lr=0")
    other = weights(torch.load(fresh / "checkpoints" / "last.ckpt", weights_only=True)["state_dict"])
    assert not all(torch.equal(other[k], v) for k, v in start.items())


def test_init_ckpt_reads_the_authors_format(root, tmp_path):
    torch.manual_seed(7)
    net = revlight.build("backbone", "stereodepth", max_disp=48)  # debug=tiny's data.max_disp
    released = {"epoch": 10, "state_dict": {f"module.{k}": v for k, v in net.state_dict().items()}}
    torch.save(released, tmp_path / "authors.tar")
    train(root, tmp_path / "t", "trainer.max_steps=1", "task.lr=0",
          f"init_ckpt={tmp_path / 'authors.tar'}")
    after = weights(torch.load(tmp_path / "t" / "checkpoints" / "last.ckpt",
                               weights_only=True)["state_dict"])
    expected = {k: v for k, v in net.state_dict().items() if k in after}
    assert expected and all(torch.equal(after[k], v) for k, v in expected.items())


def test_init_ckpt_that_does_not_fit_names_the_file(root, tmp_path):
    torch.save({"state_dict": {"module.conv.weight": torch.zeros(1)}}, tmp_path / "other.tar")
    with pytest.raises(DataError, match=r"other.tar.*does not fit backbone 'stereodepth'"):
        train(root, tmp_path / "t", "trainer.max_steps=1", f"init_ckpt={tmp_path / 'other.tar'}")


def test_ckpt_path_resumes_from_another_runs_checkpoint(root, tmp_path):
    first = tmp_path / "first"
    train(root, first, "trainer.max_steps=2")
    ckpt = first / "checkpoints" / "last.ckpt"
    result = train(root, tmp_path / "second", "logger=csv", "trainer.max_steps=4",
                   "trainer.log_every_n_steps=1", f"ckpt_path={ckpt}")
    assert result["steps"] == 4
    steps = sorted({int(r["step"]) for r in csv_rows(tmp_path / "second") if r.get("train/loss")})
    assert steps == [2, 3]  # only the steps after the checkpoint's
    with pytest.raises(DataError, match="missing.ckpt.*no such checkpoint"):
        train(root, tmp_path / "third", f"ckpt_path={tmp_path / 'missing.ckpt'}")


def test_a_finished_training_started_again_leaves_its_checkpoint_as_it_is(root, tmp_path):
    """A rerun of a training that reached its length trains nothing and rewrites nothing, so
    an evaluation recorded with the checkpoint's digest still holds; a longer run saves."""
    train(root, tmp_path, "trainer.max_steps=2")
    ckpt = tmp_path / "checkpoints" / "last.ckpt"
    before, stamp = ckpt.read_bytes(), ckpt.stat().st_mtime_ns
    again = train(root, tmp_path, "trainer.max_steps=2")
    assert again["steps"] == 2
    assert ckpt.read_bytes() == before and ckpt.stat().st_mtime_ns == stamp
    longer = train(root, tmp_path, "trainer.max_steps=3")
    assert longer["steps"] == 3 and ckpt.read_bytes() != before
    assert torch.load(ckpt, weights_only=True)["global_step"] == 3


# -- checkpoints written atomically, read weights-only ----------------------------------------
class _Payload:
    """Unpickling this runs code: it creates the file ``marker``."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def test_a_crafted_checkpoint_runs_nothing_even_with_weights_only_off(root, tmp_path,
                                                                     monkeypatch):
    marker = tmp_path / "pwned"
    (tmp_path / "run" / "checkpoints").mkdir(parents=True)
    torch.save({"state_dict": {}, "payload": _Payload(marker)},
               tmp_path / "run" / "checkpoints" / "last.ckpt")
    monkeypatch.setenv("TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD", "1")
    with pytest.raises(DataError, match="last.ckpt: cannot be read as a weights-only checkpoint"):
        train(root, tmp_path / "run", "trainer.max_steps=2")
    assert not marker.exists()
    with pytest.raises(DataError, match="weights-only"):
        train(root, tmp_path / "other", "trainer.max_steps=1",
              f"init_ckpt={tmp_path / 'run' / 'checkpoints' / 'last.ckpt'}")
    assert not marker.exists()


def test_a_save_that_fails_keeps_the_previous_checkpoint(root, tmp_path, monkeypatch):
    import os

    train(root, tmp_path, "trainer.max_steps=2", "task.checkpoint_every=1")
    last = tmp_path / "checkpoints" / "last.ckpt"
    before = last.read_bytes()

    def full_disk(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", full_disk)
    with pytest.raises(DataError, match=r"last.ckpt: could not be written \(No space left"):
        train(root, tmp_path, "trainer.max_steps=4", "task.checkpoint_every=1")
    assert last.read_bytes() == before  # intact, and nothing else left beside it
    assert sorted(p.name for p in last.parent.iterdir()) == ["last.ckpt"]
    monkeypatch.undo()
    assert train(root, tmp_path, "trainer.max_steps=4")["steps"] == 4


def test_a_truncated_checkpoint_is_named_with_the_ways_on(root, tmp_path):
    train(root, tmp_path, "trainer.max_steps=1")
    last = tmp_path / "checkpoints" / "last.ckpt"
    last.write_bytes(last.read_bytes()[:1000])
    with pytest.raises(DataError, match=r"last.ckpt: cannot be read .*task.resume=false.*delete"):
        train(root, tmp_path, "trainer.max_steps=2")
    assert train(root, tmp_path, "trainer.max_steps=2", "task.resume=false")["steps"] == 2


# -- proxies checked before the first step ----------------------------------------------------
def test_missing_and_empty_proxies_stop_before_the_first_step(root, tmp_path, caplog):
    import shutil

    import numpy as np

    from revlight.data import io

    proxies = tmp_path / "proxies"
    shutil.copytree(root / "training" / "disp_occ_0", proxies)
    (proxies / "000001_10.png").unlink()
    (proxies / "000003_10.png").unlink()
    with pytest.raises(DataError, match=r"proxies: 2 of 4 frames have no proxy file here: "
                                        r"000001_10, 000003_10"):
        run(revlight.compose(["task=train_stereo", *data_overrides(root), *SMALL,
                              f"proxies={proxies}", f"output_dir={tmp_path / 'a'}"]))
    assert not (tmp_path / "a" / "checkpoints").exists()  # no step, no checkpoint
    for i in range(4):
        io.write_disparity(proxies / f"{i:06d}_10.png", np.zeros((64, 128), np.float32))
    with pytest.raises(DataError, match="proxies: all 4 proxy files are empty"):
        run(revlight.compose(["task=train_stereo", *data_overrides(root), *SMALL,
                              f"proxies={proxies}", f"output_dir={tmp_path / 'b'}"]))
    # proxies stored x65536 (saturated): found on the first file, before any step
    import cv2

    for i in range(4):
        gt = io.read_disparity(root / "training" / "disp_occ_0" / f"{i:06d}_10.png")
        cv2.imwrite(str(proxies / f"{i:06d}_10.png"),
                    np.clip(np.round(gt * 65536), 0, 65535).astype(np.uint16))
    with pytest.raises(DataError, match=r"000000_10.png: .* saturated at 65535"):
        run(revlight.compose(["task=train_stereo", *data_overrides(root), *SMALL,
                              f"proxies={proxies}", f"output_dir={tmp_path / 'c'}"]))
    assert not (tmp_path / "c" / "checkpoints").exists()


# -- disparity scale checked where it is read --------------------------------------------------
@pytest.mark.parametrize("scale", [1, 65536])
def test_ground_truth_of_the_wrong_scale_stops_with_the_file_named(root, tmp_path, scale):
    import shutil

    import cv2
    import numpy as np

    from revlight.data import io

    copy = tmp_path / "data"
    shutil.copytree(root, copy)
    gt = copy / "testing" / "disp_occ_0" / "000001_10.png"
    values = io.read_disparity(gt)
    cv2.imwrite(str(gt), np.clip(np.round(values * scale), 0, 65535).astype(np.uint16))
    with pytest.raises(DataError, match=r"000001_10.png: .*expected round\(disparity \* 256\); "
                                        r"task=check_data"):
        run(revlight.compose(["task=evaluate", *data_overrides(copy, "testing"),
                              f"predictions={copy / 'testing' / 'disp_noc_0'}",
                              f"output_dir={tmp_path / 'e'}"]))


def test_a_training_killed_while_saving_leaves_the_previous_checkpoint(root, tmp_path):
    """A real SIGKILL of a training process between a checkpoint's write and its rename."""
    import os
    import signal
    import subprocess
    import sys
    import tempfile
    import time

    out = tmp_path / "run"
    overrides = ["task=train_stereo", *data_overrides(root), *SMALL, "trainer.accelerator=cpu",
                 f"proxies={root / 'training' / 'disp_occ_0'}", "task.checkpoint_every=1",
                 "trainer.max_steps=3", f"output_dir={out}"]
    # the second save pauses after writing its data, before the rename: killed there
    code = ("import os, time\n"
            "calls = []\n"
            "real = os.fsync\n"
            "def slow(fd):\n"
            "    calls.append(fd)\n"
            "    if len(calls) == 2:\n"
            "        print('saving', flush=True); time.sleep(120)\n"
            "    real(fd)\n"
            "os.fsync = slow\n"
            "import revlight\nfrom revlight.app import run\n"
            f"run(revlight.compose({overrides!r}))\n")
    system_tmp = set(os.listdir(tempfile.gettempdir()))
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                             stderr=subprocess.DEVNULL, text=True, cwd=tmp_path)
    try:
        assert child.stdout.readline().strip() == "saving"
        time.sleep(0.5)
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=60)
    folder = out / "checkpoints"
    left = sorted(p.name for p in folder.iterdir())
    assert "last.ckpt" in left and any(n.endswith(".tmp") for n in left)  # killed mid-save
    state = torch.load(folder / "last.ckpt", weights_only=True)
    assert state["global_step"] == 1  # the previous checkpoint, whole
    new = [Path(tempfile.gettempdir()) / n for n in
           set(os.listdir(tempfile.gettempdir())) - system_tmp]
    # no checkpoint-sized file in the system temp folder (a Stereodepth checkpoint is 100+ MB)
    assert not [p for p in new if p.is_file() and p.stat().st_size > 10_000_000]
    # the rerun resumes from it and clears what the kill left
    assert train(root, out, "trainer.max_steps=3")["steps"] == 3
    assert sorted(p.name for p in folder.iterdir()) == ["last.ckpt"]


def test_proxies_all_under_a_pixel_are_a_warning_not_an_error(root, tmp_path, caplog):
    """A network that has not learnt yet writes proxies that small: training goes on."""
    import cv2
    import numpy as np

    from revlight.data import io

    proxies = tmp_path / "proxies"
    proxies.mkdir()
    for i in range(4):
        gt = io.read_disparity(root / "training" / "disp_occ_0" / f"{i:06d}_10.png")
        cv2.imwrite(str(proxies / f"{i:06d}_10.png"), np.round(gt).astype(np.uint16))  # x1
    with caplog.at_level("WARNING", logger="revlight"):
        result = run(revlight.compose(["task=train_stereo", *data_overrides(root), *SMALL,
                                       f"proxies={proxies}", "trainer.max_steps=1",
                                       f"output_dir={tmp_path / 'o'}"]))
    assert result["steps"] == 1
    assert any("every value is under 1 px" in r.getMessage() for r in caplog.records)


def test_the_training_bar_counts_the_runs_steps_and_resumes_at_its_step(root, tmp_path, capfd):
    # 2 steps an epoch, 5 steps: one bar of 5 steps across 3 epochs, not 3 bars of 2
    train(root, tmp_path, "trainer.max_steps=5", "task.checkpoint_every=1")
    err = capfd.readouterr().err
    assert "5/5 [" in err and "2/2 [" not in err, err[-2000:]
    # the resumed run goes on from step 5 to 7 on the same scale
    train(root, tmp_path, "trainer.max_steps=7")
    err = capfd.readouterr().err
    assert "7/7 [" in err and "6/7 [" in err and "1/7 [" not in err, err[-2000:]
    # an epoch limit that ends the run first sets the total: 2 epochs of 2 steps
    train(root, tmp_path / "epochs", "trainer.max_steps=-1", "trainer.max_epochs=2")
    assert "4/4 [" in capfd.readouterr().err


# -- proxies beyond the network's max_disp -----------------------------------------------------
def test_proxies_beyond_the_networks_max_disp_are_warned_of_with_their_share(root, tmp_path,
                                                                           caplog):
    from revlight.backbones.module import StereoModule
    from revlight.data import io

    folder = root / "training" / "disp_occ_0"
    maps = [io.read_disparity(p) for p in sorted(folder.glob("*.png"))]
    valid = sum(int((m > 0).sum()) for m in maps)
    share = 100.0 * sum(int((m >= 8).sum()) for m in maps) / valid
    assert 1 < share < 99  # the scene has disparities on both sides of 8 px
    with caplog.at_level("WARNING", logger="revlight"):
        train(root, tmp_path / "a", "trainer.max_steps=1", "backbone.max_disp=8")
    (line,) = [r.getMessage() for r in caplog.records if "beyond the network's" in r.getMessage()]
    assert line.startswith(f"{share:.2f}% of the proxy pixels (in 4 maps of {folder})")
    assert "max_disp=8, which it cannot predict: they are trained on" in line
    caplog.clear()
    with caplog.at_level("WARNING", logger="revlight"):
        train(root, tmp_path / "b", "trainer.max_steps=1")  # max_disp 48: none beyond
    assert not [r for r in caplog.records if "beyond the network's" in r.getMessage()]
    module = StereoModule(backbone={"name": "stereodepth", "max_disp": 20},
                          loss={"name": "proxy", "max_disp_mask": True})
    assert module.loss_fn.max_disp == 20 and module.loss_fn.max_disp_mask
