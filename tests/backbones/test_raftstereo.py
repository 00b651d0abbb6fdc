"""RAFT-Stereo (revlight/backbones/raftstereo.py) against the official princeton-vl/RAFT-Stereo
(6068c1a): the outputs of the official code on weights and images given by formulas, stored
here; the released file format; BatchNorm frozen in training; the sequence loss and the
official one-cycle schedule. The generic contract tests (outputs, sizes, parameter names,
export) run in tests/backbones/test_backbones.py."""

from __future__ import annotations

import pytest
import torch

import revlight
from revlight.backbones.loading import load_backbone
from revlight.backbones.raftstereo import sequence_weights
from revlight.losses import SequenceLoss

from test_backbones import formula_pair, formula_state

#: variant -> (constructor arguments, eval updates, train updates, {mode: {output index:
#: [mean, std, d(0, 5, 7), d(0, 32, 64), d(0, 61, 119)]}}): the official code's outputs
#: (positive disparity = -flow_up) on formula_state weights (the skip norm's two names given
#: one value) and formula_pair(64, 128) images (x 255 for the official code), PyTorch 2.13
#: CPU; the official code run as evaluate_stereo.py (test_mode) and train_stereo.py
#: (train() then freeze_bn()) run it.
REFERENCE: dict = {
    "default": ({}, 32, 22, {
        "eval": {0: [-5.28627, 7.96872, -7.74846, -6.31803, -3.23116]},
        "train": {0: [-0.14379, 0.40378, -0.17497, -0.30912, -0.18167],
                  11: [-1.81825, 4.75599, -2.66258, -3.46056, -0.37698],
                  21: [-3.48817, 6.73296, -5.12383, -5.32032, -1.19825]},
    }),
    "realtime": ({"shared_backbone": True, "n_downsample": 3, "n_gru_layers": 2,
                  "slow_fast_gru": True}, 7, 7, {
        "eval": {0: [-1.47903, 7.9137, -1.46571, 4.59972, -2.26882]},
        "train": {0: [-0.1575, 0.9134, -0.04998, 0.37156, -0.03301],
                  3: [-0.69388, 4.29876, -0.42324, 2.42367, -0.70071],
                  6: [-1.47903, 7.9137, -1.46571, 4.59972, -2.26882]},
    }),
}


def formula_net(variant: str) -> torch.nn.Module:
    arguments, iters, train_iters, _ = REFERENCE[variant]
    net = revlight.build("backbone", "raftstereo", iters=iters, train_iters=train_iters,
                         **arguments)
    state = formula_state({k: v.shape for k, v in net.state_dict().items()})
    for key in state:  # one module under two names (norm3, downsample.1): one value
        if ".downsample.1." in key:
            state[key] = state[key.replace(".downsample.1.", ".norm3.")]
    net.load_state_dict(state)
    return net


@pytest.mark.parametrize("variant", sorted(REFERENCE))
def test_reproduces_the_official_code(variant):
    net = formula_net(variant)
    left, right = formula_pair(64, 128)
    for mode, expected in REFERENCE[variant][3].items():
        net.train(mode == "train")
        with torch.no_grad():
            got = net(left, right)
        assert len(got) == (REFERENCE[variant][2] if mode == "train" else 1)
        for index, (mean, std, *pixels) in expected.items():
            out = got[index]
            actual = [out.mean().item(), out.std().item(), out[0, 0, 5, 7].item(),
                      out[0, 0, 32, 64].item(), out[0, 0, 61, 119].item()]
            # the official code and this one agreed within 7e-6 px on these weights (float
            # sums in another order); the bar is 1e-3 px
            assert actual == pytest.approx([mean, std, *pixels], rel=0, abs=1e-3), (mode, index)


def test_loads_the_released_format_a_plain_data_parallel_state_dict(tmp_path):
    net = formula_net("realtime")
    # the released raftstereo-*.pth: torch.save(nn.DataParallel(model).state_dict())
    torch.save({f"module.{k}": v for k, v in net.state_dict().items()}, tmp_path / "rt.pth")
    loaded = load_backbone("raftstereo", tmp_path / "rt.pth", iters=7, shared_backbone=True,
                           n_downsample=3, n_gru_layers=2, slow_fast_gru=True)
    assert not loaded.training and loaded.iters == 7
    left, right = formula_pair(64, 128)
    with torch.no_grad():
        assert torch.equal(loaded(left, right)[0], net.eval()(left, right)[0])
    # the realtime model's file does not fit the default network: named, not a traceback
    with pytest.raises(revlight.data.io.DataError, match=r"does not fit backbone 'raftstereo'"):
        load_backbone("raftstereo", tmp_path / "rt.pth")


def test_the_released_names_load_the_unzipped_files_with_their_demo_arguments(
        tmp_path, monkeypatch, caplog):
    """ckpt=raftstereo-realtime (or raftstereo_realtime, torch.hub's raftstereo_realtime)
    finds the file of the official zip in the checkpoint folder and builds the realtime
    network at its 7 updates: the official code's output on these weights."""
    from revlight.backbones import known

    net = formula_net("realtime")
    monkeypatch.setenv("REVLIGHT_CHECKPOINTS", str(tmp_path))
    torch.save({f"module.{k}": v for k, v in net.state_dict().items()},
               tmp_path / "raftstereo-realtime.pth")  # its name in models.zip
    left, right = formula_pair(64, 128)
    mean, std, *pixels = REFERENCE["realtime"][3]["eval"][0]
    for name in ("raftstereo-realtime", "raftstereo_realtime"):
        loaded = load_backbone(name)
        assert loaded.iters == 7 and loaded.shared_backbone and not loaded.training
        with torch.no_grad():
            out = loaded(left, right)[0]
        actual = [out.mean().item(), out.std().item(), out[0, 0, 5, 7].item(),
                  out[0, 0, 32, 64].item(), out[0, 0, 61, 119].item()]
        assert actual == pytest.approx([mean, std, *pixels], rel=0, abs=1e-3)
    assert "no sha256 recorded for 'raftstereo-realtime' yet" in caplog.text
    for name in ("raftstereo-sceneflow", "raftstereo-middlebury", "raftstereo-eth3d",
                 "iraftstereo_rvc"):
        with pytest.raises(revlight.data.io.DataError, match=f"{name}.pth: the known checkpoint"):
            load_backbone(name)
    # the RVC model's context encoder normalises by instance, as its demo command says
    assert known.KNOWN["iraftstereo_rvc"].arguments["context_norm"] == "instance"


def test_batch_norm_is_frozen_in_training_and_gradients_flow():
    net = revlight.build("backbone", "raftstereo", train_iters=3)
    before = {k: v.clone() for k, v in net.state_dict().items() if "running" in k}
    net.train()
    bns = [m for m in net.modules() if isinstance(m, torch.nn.BatchNorm2d)]
    assert bns and not any(m.training for m in bns) and net.cnet.layer1.training
    left, right = formula_pair(64, 64)
    outputs = net(left, right)
    assert len(outputs) == 3 and len(net.loss_weights) == 3
    SequenceLoss(net.loss_weights)(outputs, torch.full_like(outputs[0], 4.0)).backward()
    assert all(torch.equal(net.state_dict()[k], v) for k, v in before.items())
    assert all(p.grad is not None for p in net.parameters())  # every level is used
    unfrozen = revlight.build("backbone", "raftstereo", train_iters=3, freeze_bn=False).train()
    assert all(m.training for m in unfrozen.modules() if isinstance(m, torch.nn.BatchNorm2d))


def test_the_sequence_loss_weighs_the_updates_as_the_official_code():
    assert sequence_weights(16) == pytest.approx([0.9 ** (15 - i) for i in range(16)])
    weights = sequence_weights(22)
    assert weights[-1] == 1 and weights[0] == pytest.approx(0.9 ** 15)
    assert weights[-2] == pytest.approx(0.9 ** (15 / 21))
    target = torch.tensor([[[[10.0, 0.0, 800.0, 20.0]]]])
    first = torch.tensor([[[[12.0, 5.0, 5.0, 20.0]]]])  # |e| on the valid pixels: 2, 0
    last = torch.tensor([[[[10.5, 5.0, 5.0, 19.0]]]])  # 0.5, 1
    loss = SequenceLoss([0.5, 1.0])
    # a pixel without a proxy and one at or above 700 px are left out; means, then weighted sum
    assert float(loss([first, last], target)) == pytest.approx(0.5 * 1.0 + 1.0 * 0.75)
    masked = SequenceLoss([0.5, 1.0], max_disp_mask=True)
    masked.max_disp = 15
    assert float(masked([first, last], target)) == pytest.approx(0.5 * 2 + 1.0 * 0.5)
    none = torch.zeros_like(target)
    assert float(loss([first, last], none)) == 0
    smooth = SequenceLoss([0.5, 1.0], beta=1.0)  # smooth L1 in place of the official L1
    # first: |e| 2 -> 1.5, 0 -> 0; last: 0.5 -> 0.125, 1 -> 0.5 (0.5 e^2 under beta 1)
    assert float(smooth([first, last], target)) == pytest.approx(0.5 * 0.75 + 1.0 * 0.3125)


def test_the_official_schedule_is_one_cycle_over_the_run_and_100_steps():
    from revlight.optim import build_optimizer, build_scheduler

    cfg = revlight.compose(["optimizer=raftstereo", "scheduler=raftstereo"])
    params = [torch.nn.Parameter(torch.zeros(3))]
    opt = build_optimizer(params, dict(cfg.optimizer), 2e-4)
    assert isinstance(opt, torch.optim.AdamW)
    assert opt.defaults["weight_decay"] == 1e-5 and opt.defaults["eps"] == 1e-8
    entry = build_scheduler(opt, dict(cfg.scheduler), milestones=(), factor=0.5,
                            milestone_interval="epoch", total_steps=1000)
    reference = torch.optim.lr_scheduler.OneCycleLR(
        torch.optim.AdamW([torch.nn.Parameter(torch.zeros(3))], lr=2e-4), max_lr=2e-4,
        total_steps=1100, pct_start=0.01, cycle_momentum=False, anneal_strategy="linear")
    rates = []
    for _ in range(1000):
        rates.append((opt.param_groups[0]["lr"], reference.optimizer.param_groups[0]["lr"]))
        opt.step()
        entry["scheduler"].step()
        reference.optimizer.step()
        reference.step()
    assert entry["interval"] == "step"
    assert [a for a, _ in rates] == pytest.approx([b for _, b in rates], rel=1e-9)
    assert rates[0][0] == pytest.approx(8e-6) and max(a for a, _ in rates) == pytest.approx(2e-4)


def test_the_experiments_train_it_as_the_official_code():
    cfg = revlight.compose(["+experiment=raftstereo_mcn_bmw"])
    assert cfg.backbone.name == "raftstereo" and cfg.loss.name == "sequence"
    assert cfg.optimizer.name == "adamw" and cfg.optimizer.weight_decay == 1e-5
    assert cfg.scheduler.name == "onecycle" and cfg.scheduler.pct_start == 0.01
    settings = cfg.task.settings.train_stereo
    assert settings.task.lr == 2e-4 and settings.trainer.gradient_clip_val == 1.0
    photo = revlight.compose(["+experiment=raftstereo_photo"])
    assert photo.task.supervision == "photo"  # the pipeline gives it loss=photo


def test_a_plain_training_of_it_defaults_to_the_official_loss_optimiser_and_schedule():
    """backbone=raftstereo alone (the loss, optimizer and scheduler groups' ``default``)
    trains as the official code does; a group named on the command line wins; the other
    networks keep the authors' smooth L1, Adam and steps."""
    cfg = revlight.compose(["task=train_stereo", "backbone=raftstereo"])
    assert dict(cfg.loss) == {"name": "sequence", "weights": None, "beta": 0.0,
                              "max_disp_mask": False, "max_value": 700.0}
    assert dict(cfg.optimizer) == dict(revlight.compose(["optimizer=raftstereo"]).optimizer)
    assert dict(cfg.scheduler) == dict(revlight.compose(["scheduler=raftstereo"]).scheduler)
    chosen = revlight.compose(["task=train_stereo", "backbone=raftstereo", "optimizer=adam",
                               "scheduler=multistep", "loss=proxy"])
    assert (chosen.optimizer.name, chosen.scheduler.name, chosen.loss.name) == (
        "adam", "multistep", "proxy")
    for network in ("stereodepth", "psmnet", "gwcnet", "iresnet"):
        other = revlight.compose(["task=train_stereo", f"backbone={network}"])
        assert dict(other.loss) == dict(revlight.compose(["loss=proxy"]).loss)
        assert dict(other.optimizer) == dict(revlight.compose(["optimizer=adam"]).optimizer)
        assert dict(other.scheduler) == {"name": "multistep"}
