"""trainer=ddp: two CPU processes (gloo) for train_stereo and the per-frame tasks (proxies,
distill, predict, evaluate), launched by Lightning from the command line; each frame is
computed once, by one process, and the outputs and metrics equal a single-process run's."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
import torch

import revlight
from revlight.app import run

# debug=tiny with 5 training frames: an odd count, split 3 + 2 between the two processes
DATA = ["debug=tiny", "data.n_train=5", "data.limit=5", "data.split=training"]
DDP = ["trainer=ddp", "trainer.devices=2", "trainer.accelerator=cpu"]


def one_thread(overrides):
    """One run in this process with one thread, as each of the two processes on this 2-core
    machine gets: float sums in the convolutions then run in the same order, and the files
    can be compared byte for byte."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return run(revlight.compose([*overrides, "trainer.accelerator=cpu"]))
    finally:
        torch.set_num_threads(threads)


def counts(what, stderr):
    """(computed, kept) per process, from the per-frame tasks' log lines."""
    return {int(rank): (int(done), int(kept)) for done, kept, rank in re.findall(
        what + r": (\d+) frames computed, (\d+) kept from an earlier run \(process (\d) of 2\)",
        stderr)}


def same_files(one: Path, two: Path, names: list[str]) -> None:
    a, b = sorted(one.iterdir()), sorted(two.iterdir())
    assert [p.name for p in b] == [p.name for p in a] == names
    assert all(x.read_bytes() == y.read_bytes() for x, y in zip(a, b))


def same_metrics(one: Path, two: Path) -> None:
    """Equal metrics: sums over two processes' frames, equal up to the order of the sums."""
    a, b = (json.loads((d / "metrics.json").read_text()) for d in (one, two))
    assert a.keys() == b.keys() and a.pop("protocol") == b.pop("protocol")
    for region in a:
        assert b[region] == pytest.approx(a[region], rel=1e-9, abs=1e-9), region


FRAMES = [f"{i:06d}_10.png" for i in range(5)]


def cli(*overrides):
    done = subprocess.run([sys.executable, "-m", "revlight", *overrides], capture_output=True,
                          text=True, timeout=400)
    assert done.returncode == 0, done.stderr[-3000:]
    return done


@pytest.fixture(scope="module")
def mcn(tmp_path_factory):
    root = tmp_path_factory.mktemp("ddp")
    data = [f"data.root={root / 'data'}", *DATA]
    run(revlight.compose(["task=proxies", *data, "task.right=true", f"output_dir={root / 'bmw'}"]))
    run(revlight.compose(["task=train_mcn", *data, f"proxies={root / 'bmw' / 'proxies'}",
                          f"task.proxies_right={root / 'bmw' / 'proxies_right'}",
                          "trainer.accelerator=cpu", "task.val_frames=0",
                          f"output_dir={root / 'mcn'}"]))
    return root, data


def test_ddp_distill_splits_the_frames_between_two_processes(mcn):
    root, data = mcn
    common = ["task=distill", *data, f"proxies={root / 'bmw' / 'proxies'}",
              f"ckpt={root / 'mcn' / 'checkpoints' / 'last.ckpt'}", "consensus=arc",
              "consensus.n=4", "consensus.batch=2"]
    one_thread([*common, f"output_dir={root / 'one'}"])
    done = cli(*common, *DDP, f"output_dir={root / 'two'}")
    # 5 frames: process 0 computes 3, process 1 computes 2, none twice
    assert counts("distill", done.stderr) == {0: (3, 0), 1: (2, 0)}, done.stderr[-3000:]
    for kind in ("consensus", "variance"):
        # per-frame seeds: the same files whichever process computed them
        same_files(root / "one" / kind, root / "two" / kind, FRAMES)
    assert (root / "two" / "metrics.json").read_text() == (root / "one" / "metrics.json").read_text()
    assert done.stdout.count("consensus proxies of synth training (5 frames)") == 1


def test_ddp_train_stereo_splits_each_epoch_between_two_processes(mcn, tmp_path):
    root, data = mcn
    done = cli("task=train_stereo", *data, "data.limit=4", "backbone=stereodepth", "proxy=gt",
               *DDP, "trainer.max_steps=-1", "trainer.max_epochs=1", "task.batch_size=1",
               f"output_dir={tmp_path}")
    # 4 frames, batch 1, two processes: 2 steps an epoch (one process alone takes 4)
    assert done.stdout.count("for 2 steps (2 processes)") == 1, done.stdout
    checkpoint = torch.load(tmp_path / "checkpoints" / "last.ckpt", map_location="cpu",
                            weights_only=True)
    assert checkpoint["global_step"] == 2
    net = revlight.load_backbone("stereodepth", tmp_path / "checkpoints" / "last.ckpt",
                                 max_disp=48)
    assert not net.training
    # the outputs, and the run's record (Hydra's .hydra/, the log of each process, the
    # folder's claim: one lock and one settings record, rank 0's)
    names = {p.name for p in tmp_path.iterdir()}
    logs = {n for n in names if n.endswith(".log")}
    assert names - logs == {".hydra", ".revlight", "checkpoints"}, names
    assert sorted(p.name for p in (tmp_path / ".revlight").iterdir()) == ["lock",
                                                                         "train_stereo.json"]
    assert "revlight.log" in logs and any("process_1" in n for n in logs), logs


def test_ddp_proxies_split_the_frames_resume_and_sum_the_metrics(mcn):
    root, data = mcn
    common = ["task=proxies", *data, "task.right=true"]
    one_thread([*common, f"output_dir={root / 'proxies_one'}"])
    done = cli(*common, *DDP, f"output_dir={root / 'proxies_two'}")
    assert counts("proxies", done.stderr) == {0: (3, 0), 1: (2, 0)}, done.stderr[-3000:]
    for kind in ("proxies", "proxies_right"):
        same_files(root / "proxies_one" / kind, root / "proxies_two" / kind, FRAMES)
    same_metrics(root / "proxies_one", root / "proxies_two")
    assert done.stdout.count("(5 frames: 5 written, 0 kept)") == 1, done.stdout
    # a second run keeps every frame, in either process
    again = cli(*common, *DDP, f"output_dir={root / 'proxies_two'}")
    assert counts("proxies", again.stderr) == {0: (0, 3), 1: (0, 2)}, again.stderr[-3000:]
    assert again.stdout.count("(5 frames: 0 written, 5 kept)") == 1, again.stdout


@pytest.fixture(scope="module")
def stereo(mcn):
    root, data = mcn
    out = root / "stereo"
    run(revlight.compose(["task=train_stereo", *data, "backbone=stereodepth", "proxy=gt",
                          "trainer.accelerator=cpu", "trainer.max_steps=2", "task.batch_size=1",
                          f"output_dir={out}"]))
    return ["backbone=stereodepth", f"ckpt={out / 'checkpoints' / 'last.ckpt'}"]


def test_ddp_predict_and_evaluate_split_the_frames_and_sum_the_metrics(mcn, stereo):
    root, data = mcn
    predict = ["task=predict", *data, *stereo]
    one_thread([*predict, f"output_dir={root / 'predict_one'}"])
    done = cli(*predict, *DDP, f"output_dir={root / 'predict_two'}")
    assert counts("predict", done.stderr) == {0: (3, 0), 1: (2, 0)}, done.stderr[-3000:]
    same_files(root / "predict_one" / "predictions", root / "predict_two" / "predictions", FRAMES)
    assert done.stdout.count("5 prediction(s) written, 0 kept") == 1, done.stdout
    # scoring a folder: each process scores its frames, the sums equal one process's
    evaluate = ["task=evaluate", *data, f"predictions={root / 'predict_one' / 'predictions'}"]
    one_thread([*evaluate, f"output_dir={root / 'evaluate_one'}"])
    done = cli(*evaluate, *DDP, f"output_dir={root / 'evaluate_two'}")
    assert counts("evaluate", done.stderr) == {0: (0, 3), 1: (0, 2)}, done.stderr[-3000:]
    same_metrics(root / "evaluate_one", root / "evaluate_two")
    assert done.stdout.count("synth training: 5 frames") == 1, done.stdout
    # a checkpoint: each process predicts its frames first, then scores them
    done = cli("task=evaluate", *data, *stereo, *DDP, f"output_dir={root / 'evaluate_ckpt'}")
    assert counts("evaluate", done.stderr) == {0: (3, 0), 1: (2, 0)}, done.stderr[-3000:]
    same_files(root / "predict_one" / "predictions", root / "evaluate_ckpt" / "predictions", FRAMES)
    same_metrics(root / "evaluate_one", root / "evaluate_ckpt")


def test_ddp_pipeline_runs_every_stage_in_both_processes(tmp_path):
    # Every stage of an experiment, two processes: rank 0 alone locks and records the
    # stages; one testing frame for two processes leaves one of them without a frame.
    out = tmp_path / "out"
    done = cli("+experiment=stereodepth_mcn_bmw", "debug=tiny", f"data.root={tmp_path / 'synth'}",
               "data.n_train=4", "data.limit=4", "schedule.train_frames=4", "test_data=null",
               *DDP, f"output_dir={out}")
    stages = json.loads((out / "stages.json").read_text())
    assert list(stages) == ["proxies", "train_mcn", "distill", "train_stereo", "evaluate"]
    assert all((Path(s["folder"]) / "stage.json").is_file() for s in stages.values())
    assert counts("evaluate", done.stderr) == {0: (1, 0), 1: (0, 0)}, done.stderr[-3000:]
    assert done.stdout.count("stereodepth_mcn_bmw: proxies -> train_mcn") == 1, done.stdout
    assert "noc" in json.loads((out / "metrics.json").read_text())
