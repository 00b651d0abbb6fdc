"""trainer=ddp: two CPU processes (gloo) for train_stereo and distill, launched by Lightning
from the command line; each frame is computed once, by one process, and the outputs equal a
single-process run's."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest
import torch

import revlight
from revlight.app import run

DATA = ["data.n_train=5", "data.n_test=1", "data.height=64", "data.width=128",
        "data.max_disp=32", "data.split=training", "data.loader.num_workers=0"]
DDP = ["trainer=ddp", "trainer.devices=2", "trainer.accelerator=cpu"]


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
    run(revlight.compose(["task=train_mcn", *data, "completion.width=0.25",
                          f"proxies={root / 'bmw' / 'proxies'}",
                          f"task.proxies_right={root / 'bmw' / 'proxies_right'}", "trainer.accelerator=cpu",
                          "logger=none", "task.val_frames=0", "trainer.max_steps=1",
                          "data.loader.crop=[64,128]", f"output_dir={root / 'mcn'}"]))
    return root, data


def test_ddp_distill_splits_the_frames_between_two_processes(mcn):
    root, data = mcn
    common = ["task=distill", *data, "completion.width=0.25", f"proxies={root / 'bmw' / 'proxies'}",
              f"ckpt={root / 'mcn' / 'checkpoints' / 'last.ckpt'}", "consensus=arc",
              "consensus.n=4", "consensus.batch=2"]
    # One thread, as each of the two processes on this 2-core machine gets: float sums in the
    # convolutions then run in the same order, and the files can be compared byte for byte.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        run(revlight.compose([*common, "trainer.accelerator=cpu", f"output_dir={root / 'one'}"]))
    finally:
        torch.set_num_threads(threads)
    done = cli(*common, *DDP, f"output_dir={root / 'two'}")
    # 5 frames: process 0 computes 3, process 1 computes 2, none twice
    counts = {int(rank): int(n) for n, rank in re.findall(
        r"distill: (\d+) frames computed, 0 kept from an earlier run \(process (\d) of 2\)",
        done.stderr)}
    assert counts == {0: 3, 1: 2}, done.stderr[-3000:]
    for kind in ("consensus", "variance"):
        one = sorted((root / "one" / kind).iterdir())
        two = sorted((root / "two" / kind).iterdir())
        assert [p.name for p in two] == [p.name for p in one] == [f"{i:06d}_10.png" for i in range(5)]
        # per-frame seeds: the same files whichever process computed them
        assert all(a.read_bytes() == b.read_bytes() for a, b in zip(one, two))
    assert (root / "two" / "metrics.json").read_text() == (root / "one" / "metrics.json").read_text()
    assert done.stdout.count("consensus proxies of synth training (5 frames)") == 1


def test_ddp_train_stereo_splits_each_epoch_between_two_processes(mcn, tmp_path):
    root, data = mcn
    done = cli("task=train_stereo", *data, "data.limit=4", "backbone=stereodepth",
               "backbone.max_disp=32", "proxy=gt", *DDP, "trainer.max_epochs=1",
               "task.batch_size=1", "task.crop=[64,128]", "logger=none", f"output_dir={tmp_path}")
    # 4 frames, batch 1, two processes: 2 steps an epoch (one process alone takes 4)
    assert done.stdout.count("for 2 steps (2 processes)") == 1, done.stdout
    checkpoint = torch.load(tmp_path / "checkpoints" / "last.ckpt", map_location="cpu",
                            weights_only=True)
    assert checkpoint["global_step"] == 2
    net = revlight.load_backbone("stereodepth", tmp_path / "checkpoints" / "last.ckpt",
                                 max_disp=32)
    assert not net.training
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoints"]
