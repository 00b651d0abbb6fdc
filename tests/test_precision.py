"""Mixed precision (``trainer.precision``) for the MCN's and the stereo networks' training.

On the CPU Lightning's ``bf16-mixed`` runs the same autocast path as ``16-mixed`` on CUDA:
the networks' convolutions in half precision, the weights, losses and checkpoints in float32.
"""

from __future__ import annotations

import math

import pytest
import torch

import revlight
from revlight.app import run

DATA = ["debug=tiny", "data.split=training"]  # 2 frames of 64 x 128, max_disp 48, crop 64 x 128


@pytest.fixture(scope="module")
def proxies(tmp_path_factory):
    root = tmp_path_factory.mktemp("precision")
    data = [*DATA, f"data.root={root / 'data'}"]
    run(revlight.compose(["task=proxies", *data, "task.right=true", f"output_dir={root / 'bmw'}"]))
    return root, data


def train(run_id, root, data, precision, name):
    task = run_id.split(":")[0]
    common = {
        "train_mcn": ["task.val_frames=0", f"task.proxies_right={root / 'bmw' / 'proxies_right'}"],
        "train_stereo": ["backbone=stereodepth", "task.batch_size=1"],
        # RAFT-Stereo with its own training (sequence loss, AdamW, one cycle), 3 updates
        "train_stereo:raftstereo": ["backbone=raftstereo", "task.batch_size=1"],
    }[run_id]
    out = root / f"{run_id.replace(':', '_')}_{name}"
    result = run(revlight.compose([
        f"task={task}", *data, *common, f"proxies={root / 'bmw' / 'proxies'}",
        "trainer.accelerator=cpu", f"trainer.precision={precision}", "trainer.max_steps=2",
        f"output_dir={out}"]))
    state = torch.load(out / "checkpoints" / "last.ckpt", map_location="cpu",
                       weights_only=True)["state_dict"]
    return result, state


@pytest.mark.parametrize("task", ["train_mcn", "train_stereo", "train_stereo:raftstereo"])
def test_mixed_precision_trains_in_half_precision_and_keeps_float32_weights(proxies, task):
    root, data = proxies
    full, _ = train(task, root, data, "32-true", "full")
    mixed, state = train(task, root, data, "bf16-mixed", "mixed")
    assert mixed["steps"] == 2
    assert math.isfinite(mixed["train/loss"])
    # the same seed and batches: the loss differs only by the half-precision arithmetic
    assert mixed["train/loss"] != full["train/loss"]
    assert mixed["train/loss"] == pytest.approx(full["train/loss"], rel=0.1)
    weights = [v for v in state.values() if v.is_floating_point()]
    assert weights and all(v.dtype == torch.float32 and torch.isfinite(v).all() for v in weights)


def test_raftstereo_under_autocast_keeps_its_correlation_and_output_in_float32(monkeypatch):
    """As the official code's --mixed_precision: the encoders and the GRUs run in half
    precision, the correlation volume, its lookups and the upsampled output in float32."""
    import revlight.backbones.raftstereo as raftstereo

    volumes = []
    build = raftstereo.CorrPyramid.__init__

    def recorded(self, *args):
        build(self, *args)
        volumes.append(self.pyramid[0].dtype)

    monkeypatch.setattr(raftstereo.CorrPyramid, "__init__", recorded)
    torch.manual_seed(0)
    net = revlight.build("backbone", "raftstereo", iters=4).eval()
    left, right = torch.rand(1, 3, 64, 96), torch.rand(1, 3, 64, 96)
    with torch.no_grad():
        full = net(left, right)[-1]
        with torch.autocast("cpu", dtype=torch.bfloat16):
            mixed = net(left, right)[-1]
    assert volumes == [torch.float32, torch.float32]
    assert mixed.dtype == torch.float32 and torch.isfinite(mixed).all()
    # bfloat16's 8 bits of mantissa through 4 updates: close to float32, not equal
    assert 0 < float((mixed - full).abs().mean()) < 0.1 * float(full.abs().mean()) + 0.05
