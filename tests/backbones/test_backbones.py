"""Deep stereo backbones (revlight/backbones/): outputs, sizes, the authors' parameter names
and checkpoints, the shared cost volumes, soft-argmin and warping, and TorchScript export.

``tests/fixtures/upstream_keys/<name>.tsv`` lists the state_dict of the authors' networks
(FilippoAleotti/Reversing, names without DataParallel's ``module.``), one ``name<TAB>shape``
a line. ``REFERENCE`` holds outputs of the authors' own code, run on the CPU with weights and
images given by the formulas of :func:`formula_state` and :func:`formula_pair`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import torch
import torch.nn.functional as F

import revlight
from revlight.backbones import common
from revlight.backbones.export import export_onnx, export_torchscript
from revlight.backbones.loading import load_backbone
from revlight.backbones.psmnet import ClampedAvgPool
from revlight.data.io import DataError

KEYS = Path(__file__).resolve().parents[1] / "fixtures" / "upstream_keys"
NAMES = ["stereodepth", "psmnet", "gwcnet", "iresnet", "raftstereo"]
#: Parameters of the original networks (millions) and the outputs they return in training
#: (RAFT-Stereo: one per update, train_iters 22).
PARAMETERS = {"stereodepth": 14.85, "psmnet": 5.22, "gwcnet": 6.91, "iresnet": 42.76,
              "raftstereo": 11.12}
TRAIN_OUTPUTS = {"stereodepth": 3, "psmnet": 3, "gwcnet": 3, "iresnet": 6, "raftstereo": 22}
MULTIPLE = {"stereodepth": 32, "psmnet": 16, "gwcnet": 16, "iresnet": 64, "raftstereo": 32}
#: Small inputs each network accepts (H x W), for fast tests; max_disp 16 by default.
SIZE = {"stereodepth": (64, 64), "psmnet": (32, 64), "gwcnet": (32, 64), "iresnet": (64, 64),
        "raftstereo": (64, 64)}
#: Parameters no training output depends on: ResNet's classifier, kept for the checkpoints,
#: and GwcNet's classif0, which the authors' version computes and drops.
UNUSED = {"stereodepth": ("encoder.encoder.fc.",), "psmnet": (), "gwcnet": ("classif0.",),
          "iresnet": (), "raftstereo": ()}
DEVICES = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])


def upstream_shapes(name: str) -> dict[str, list[int]]:
    shapes = {}
    for line in (KEYS / f"{name}.tsv").read_text().splitlines():
        key, shape = line.split("\t")
        shapes[key] = json.loads(shape)
    return shapes


def build(name: str, max_disp: int = 16, **kwargs):
    torch.manual_seed(0)
    return revlight.build("backbone", name, max_disp=max_disp, **kwargs)


def random_pair(batch: int = 1, height: int = 32, width: int = 64, device: str = "cpu"):
    g = torch.Generator().manual_seed(1)
    left = torch.rand(batch, 3, height, width, generator=g)
    right = torch.rand(batch, 3, height, width, generator=g)
    return left.to(device), right.to(device)


# -- weights and images given by formulas (for the reference outputs) -----------------------
def formula_state(shapes: dict[str, torch.Size]) -> dict[str, torch.Tensor]:
    """Deterministic weights for a state_dict layout: scaled sine waves, no RNG involved."""
    state = {}
    for i, key in enumerate(sorted(shapes)):
        shape = torch.Size(shapes[key])
        if key.endswith("num_batches_tracked"):
            state[key] = torch.tensor(0)
            continue
        n = shape.numel()
        wave = torch.sin(torch.arange(n, dtype=torch.float64) * 0.731 + i * 1.37).view(shape)
        if key.endswith("running_var"):
            value = 1.0 + 0.25 * wave.abs()
        elif key.endswith("running_mean"):
            value = 0.05 * wave
        elif len(shape) == 1 and key.endswith("weight"):  # batch-norm scale
            value = 1.0 + 0.1 * wave
        elif len(shape) == 1:  # biases
            value = 0.05 * wave
        else:  # He-like scale, the sine's variance being 1/2
            value = wave * (4.0 / (n // shape[0])) ** 0.5
        state[key] = value.float()
    return state


def formula_pair(height: int, width: int, shift: int = 4):
    """A smooth colour texture and its view shifted by ``shift`` px (left x = right x - shift)."""
    y = torch.arange(height, dtype=torch.float64).view(height, 1)
    x = torch.arange(width + shift, dtype=torch.float64).view(1, -1)
    channels = [
        0.5 + 0.2 * torch.sin(0.31 * x + 0.17 * y + c) + 0.15 * torch.sin(0.07 * x * (c + 1))
        * torch.cos(0.11 * y + 0.5 * c) + 0.1 * torch.sin(1.3 * x + 0.9 * y * (c + 1))
        for c in range(3)
    ]
    texture = torch.stack(channels).float().unsqueeze(0)
    return texture[..., :width].contiguous(), texture[..., shift:shift + width].contiguous()


#: name -> (height, width, max_disp, {mode: [[mean, std, d(0, 5, 7), d(0, h/2, w/2),
#: d(0, h-3, w-9)] per output]}), from the authors' code (FilippoAleotti/Reversing, PyTorch
#: 2.13 CPU, iResNet's grid_sample with align_corners=True as on their PyTorch 1.0.1; for
#: Stereodepth its ResNet-18 part is torchvision's layout, here written anew).
REFERENCE: dict = {
    "stereodepth": (64, 128, 32, {
        "eval": [
            [15.76939, 0.96455, 15.90696, 15.53281, 15.57877],
        ],
        "train": [
            [15.25125, 10.45233, 6.09964, 13.18795, 9.04531],
            [15.52084, 8.23875, 10.54557, 8.01578, 17.84117],
            [16.33082, 7.99804, 13.17408, 7.43356, 8.81545],
        ],
    }),
    "psmnet": (256, 512, 32, {
        "eval": [
            [15.517, 0.54666, 15.44506, 15.46298, 15.89735],
        ],
        "train": [
            [15.54324, 0.83793, 15.59791, 15.65618, 15.44869],
            [15.5145, 1.08065, 15.65292, 15.61423, 15.40594],
            [15.5673, 1.31757, 15.68776, 15.64675, 15.60026],
        ],
    }),
    "gwcnet": (64, 128, 32, {
        "eval": [
            [15.49142, 0.0834, 15.60565, 15.40264, 15.44259],
        ],
        "train": [
            [15.46447, 0.57135, 15.25997, 13.97285, 15.58559],
            [15.54575, 1.02261, 15.37804, 14.99341, 15.10291],
            [15.46656, 0.7623, 15.62472, 15.12664, 15.56745],
        ],
    }),
    "iresnet": (64, 128, 192, {
        "eval": [
            [0.04542, 0.09876, -0.06212, 0.15215, -0.02633],
        ],
        "train": [
            [-0.04708, 0.00491, -0.05018, -0.04445, -0.04951],
            [-0.03629, 0.00633, -0.03777, -0.03545, -0.02358],
            [0.03462, 0.00636, 0.03194, 0.0371, 0.03052],
            [-0.0472, 0.04159, -0.06049, -0.03356, 0.09868],
            [-0.01709, 0.06082, -0.0374, -0.04594, 0.04061],
            [0.04542, 0.09876, -0.06212, 0.15215, -0.02633],
        ],
    }),
}


@pytest.mark.parametrize("name", sorted(REFERENCE))  # RAFT-Stereo's: tests/backbones/test_raftstereo.py
def test_reproduces_the_authors_code(name):
    height, width, max_disp, expected = REFERENCE[name]
    net = build(name, max_disp=max_disp)
    net.load_state_dict(formula_state({k: v.shape for k, v in net.state_dict().items()}))
    left, right = formula_pair(height, width)
    for mode, outputs in expected.items():
        net.train(mode == "train")
        with torch.no_grad():
            got = net(left, right)
        assert len(got) == len(outputs)
        for out, (mean, std, *pixels) in zip(got, outputs):
            points = [out[0, 0, 5, 7], out[0, 0, height // 2, width // 2],
                      out[0, 0, height - 3, width - 9]]
            actual = [out.mean().item(), out.std().item(), *(p.item() for p in points)]
            # Last-bit differences (the correlation's sums run in another order, and CPUs with
            # other vector units pick other convolution kernels) grow through train-mode batch
            # statistics of one small volume (Stereodepth's 1/32 features are 2 x 4 here): the
            # map's mean and std stay within 4e-3 px, single pixels were seen 3e-2 px off, on
            # outputs of about 15 px. A wrong layer moves the mean and std by pixels.
            if mode == "train":
                assert actual[:2] == pytest.approx([mean, std], rel=0, abs=5e-3), mode
                assert actual[2:] == pytest.approx(pixels, rel=0, abs=0.1), mode
            else:
                assert actual == pytest.approx([mean, std, *pixels], rel=0, abs=1e-4), mode


# -- outputs --------------------------------------------------------------------------------
@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("name", NAMES)
def test_outputs_in_training_and_eval(name, device):
    net = build(name).to(device)
    height, width = SIZE[name]
    left, right = random_pair(2, height, width, device)
    net.train()
    outputs = net(left, right)
    assert len(outputs) == TRAIN_OUTPUTS[name] == len(net.loss_weights)
    for out in outputs:
        assert out.shape == (2, 1, height, width) and out.dtype == torch.float32
        assert out.device.type == device and torch.isfinite(out).all()
    # Every parameter but the documented unused ones gets a gradient from the outputs.
    sum(out.mean() for out in outputs).backward()
    no_grad = {k for k, p in net.named_parameters() if p.grad is None}
    assert no_grad == {k for k, _ in net.named_parameters() if k.startswith(UNUSED[name])}
    net.eval()
    with torch.no_grad():
        (finest,) = net(left, right)
    assert finest.shape == (2, 1, height, width) and torch.isfinite(finest).all()
    if name in ("psmnet", "gwcnet"):  # soft-argmin over 0 .. max_disp - 1
        assert finest.min() >= 0 and finest.max() <= 15 + 1e-4
    if name == "stereodepth":  # sigmoid * max_disp
        assert finest.min() > 0 and finest.max() < 16


def test_stereodepth_heads_start_at_init_disp():
    """init_disp sets where the sigmoid heads start; the default starts near max_disp / 2."""
    left, right = random_pair(height=64, width=64)
    for init, low, high in ((None, 24, 48), (6.0, 4, 12), (50.0, 44, 58)):
        net = build("stereodepth", max_disp=64, init_disp=init)
        with torch.no_grad():
            outputs = net.train()(left, right)
        for disparity in outputs:  # every scale, coarse to fine
            assert low < disparity.median() < high, (init, disparity.median())
    for bad in (0, -1, 64, 70):
        with pytest.raises(ValueError, match="init_disp must lie in"):
            build("stereodepth", max_disp=64, init_disp=bad)


def test_gwcnet_can_return_the_original_four_maps():
    net = build("gwcnet", num_outputs=4)
    assert net.loss_weights == (0.5, 0.5, 0.7, 1.0)
    left, right = random_pair()
    assert len(net.train()(left, right)) == 4
    with torch.no_grad():
        assert len(net.eval()(left, right)) == 1
    with pytest.raises(ValueError, match="3 or 4"):
        build("gwcnet", num_outputs=2)


def test_iresnet_ignores_max_disp():
    left, right = random_pair(height=64, width=64)
    with torch.no_grad():
        a = build("iresnet", max_disp=32).eval()(left, right)[0]
        b = build("iresnet", max_disp=192).eval()(left, right)[0]
    assert torch.equal(a, b)


@pytest.mark.parametrize("name", NAMES)
def test_sizes_that_are_not_multiples_are_refused(name):
    net = build(name).eval()
    m = MULTIPLE[name]
    with pytest.raises(ValueError, match=f"{name} needs H and W that are multiples of {m}"):
        net(*random_pair(height=m, width=2 * m + 8))
    with pytest.raises(ValueError, match="differ in shape"):
        net(random_pair(height=m, width=m)[0], random_pair(height=m, width=2 * m)[1])
    if name == "stereodepth":  # its reflection padding needs 2 px at 1/32
        with pytest.raises(ValueError, match="stereodepth needs H and W of at least 64"):
            net(*random_pair(height=32, width=64))


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="max_disp a positive multiple of 16"):
        build("psmnet", max_disp=40)
    with pytest.raises(ValueError, match="returns 3 maps in training; got 2 loss weights"):
        build("psmnet", loss_weights=[0.5, 1.0])
    assert build("psmnet", loss_weights=[0.5, 0.7, 1.0]).loss_weights == (0.5, 0.7, 1.0)


def test_registered_with_configs():
    assert set(NAMES) <= set(revlight.available("backbone"))
    for name in NAMES:
        cfg = revlight.compose([f"backbone={name}"])
        assert cfg.backbone.name == name
        net = revlight.build_from_config("backbone", cfg.backbone)
        assert net.max_disp == cfg.backbone.max_disp
        if cfg.backbone.loss_weights is not None:  # null: the network's own (RAFT-Stereo's)
            assert list(net.loss_weights) == list(cfg.backbone.loss_weights)


# -- parameters and the authors' names ------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
def test_parameter_count_and_names_are_the_authors(name):
    net = build(name, max_disp=192)
    count = sum(p.numel() for p in net.parameters())
    assert count / 1e6 == pytest.approx(PARAMETERS[name], rel=0.01)
    ours = {k: list(v.shape) for k, v in net.state_dict().items()}
    assert ours == upstream_shapes(name)  # the conversion is the identity


def _authors_checkpoint(name: str, path: Path) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(2)
    state = {}
    for key, shape in upstream_shapes(name).items():
        if key.endswith("num_batches_tracked"):
            state[key] = torch.tensor(7)
        else:
            state[key] = torch.randn(shape, generator=g)
    for key in state:  # RAFT-Stereo's skip norm is one module under two names: one value
        if ".downsample.1." in key and key.replace(".downsample.1.", ".norm3.") in state:
            state[key] = state[key.replace(".downsample.1.", ".norm3.")]
    torch.save({"epoch": 10, "state_dict": {f"module.{k}": v for k, v in state.items()},
                "optimizer": {"state": {}, "param_groups": [{"lr": 1e-4}]}}, path)
    return state


@pytest.mark.parametrize("name", NAMES)
def test_loads_the_authors_release_format(name, tmp_path):
    state = _authors_checkpoint(name, tmp_path / f"{name}.tar")
    net = load_backbone(name, tmp_path / f"{name}.tar", max_disp=192)
    assert not net.training
    loaded = net.state_dict()
    assert loaded.keys() == state.keys()
    for key, value in state.items():
        assert torch.equal(loaded[key], value), key


def test_loads_a_revlight_checkpoint_and_a_plain_state_dict(tmp_path):
    source = build("psmnet")
    for p in source.parameters():
        p.data.normal_()
    lightning = {"state_dict": {**{f"backbone.{k}": v for k, v in source.state_dict().items()},
                                "loss.scale": torch.ones(1)},
                 "epoch": 1, "global_step": 5, "hyper_parameters": {"lr": 1e-4}}
    torch.save(lightning, tmp_path / "last.ckpt")
    torch.save(source.state_dict(), tmp_path / "plain.pth")
    for path in (tmp_path / "last.ckpt", tmp_path / "plain.pth"):
        net = revlight.load_backbone("psmnet", path, max_disp=32)
        assert not net.training
        for key, value in source.state_dict().items():
            assert torch.equal(net.state_dict()[key], value), (path, key)


def test_missing_batch_norm_counters_are_filled(tmp_path):
    state = {k: v for k, v in build("stereodepth").state_dict().items()
             if not k.endswith("num_batches_tracked")}
    torch.save({"state_dict": state}, tmp_path / "old.pth")
    net = load_backbone("stereodepth", tmp_path / "old.pth", max_disp=32)
    assert net.state_dict()["encoder.encoder.bn1.num_batches_tracked"] == 0


def test_checkpoints_that_do_not_fit_are_named(tmp_path):
    state = build("psmnet").state_dict()
    wrong = dict(state)
    wrong["dres0.0.0.weight"] = torch.zeros(32, 60, 3, 3, 3)
    del wrong["classif3.2.weight"]
    wrong["extra.weight"] = torch.zeros(1)
    path = tmp_path / "wrong.tar"
    torch.save({"state_dict": {f"module.{k}": v for k, v in wrong.items()}}, path)
    with pytest.raises(DataError) as info:
        load_backbone("psmnet", path, max_disp=32)
    message = str(info.value)
    assert str(path) in message and "backbone 'psmnet'" in message
    assert "1 missing key(s): classif3.2.weight" in message
    assert "1 unexpected key(s): extra.weight" in message
    assert "dres0.0.0.weight: checkpoint [32, 60, 3, 3, 3] vs model [32, 64, 3, 3, 3]" in message
    # Another network's checkpoint: many keys, listed in part.
    torch.save(build("gwcnet").state_dict(), tmp_path / "gwc.pth")
    with pytest.raises(DataError, match=r"unexpected key\(s\): .* and \d+ more"):
        load_backbone("psmnet", tmp_path / "gwc.pth", max_disp=32)


def test_unreadable_checkpoints_are_named(tmp_path):
    with pytest.raises(DataError, match="no such checkpoint file"):
        load_backbone("psmnet", tmp_path / "absent.tar")
    (tmp_path / "text.tar").write_text("not a checkpoint")
    with pytest.raises(DataError, match="text.tar: cannot be read"):
        load_backbone("psmnet", tmp_path / "text.tar")
    torch.save([torch.zeros(1)], tmp_path / "list.tar")
    with pytest.raises(DataError, match="holds a list"):
        load_backbone("psmnet", tmp_path / "list.tar")
    torch.save({"epoch": 3}, tmp_path / "empty.tar")
    with pytest.raises(DataError, match="holds no tensors"):
        load_backbone("psmnet", tmp_path / "empty.tar")
    # Not plain weights: weights_only refuses to unpickle arbitrary objects.
    torch.save({"state_dict": {}, "net": ClampedAvgPool(3)}, tmp_path / "object.tar")
    with pytest.raises(DataError, match="weights-only"):
        load_backbone("psmnet", tmp_path / "object.tar")


# -- shared pieces against naive references -------------------------------------------------
def test_disparity_regression_by_hand():
    # Scores [0, ln 3]: probabilities 1/4, 3/4 -> 0.75. Equal scores over 0..3 -> 1.5.
    scores = torch.tensor([0.0, math.log(3.0)]).view(1, 2, 1, 1)
    assert common.disparity_regression(scores).item() == pytest.approx(0.75)
    flat = torch.zeros(2, 4, 3, 5)
    out = common.disparity_regression(flat)
    assert out.shape == (2, 1, 3, 5) and torch.allclose(out, torch.full_like(out, 1.5))
    # A peaked score picks its disparity.
    peaked = torch.full((1, 6, 1, 1), -50.0)
    peaked[0, 4] = 50.0
    assert common.disparity_regression(peaked).item() == pytest.approx(4.0)


def test_full_resolution_regression_upsamples_disparity_levels():
    # One quarter-resolution level per 4 full-resolution disparities: a peak at level 2 of 4
    # (align_corners: level i sits at disparity i * (16 - 1) / (4 - 1) = 5 i) -> about 10.
    cost = torch.full((1, 1, 4, 2, 3), -30.0)
    cost[:, :, 2] = 30.0
    out = common.regress_full_resolution(cost, max_disp=16, height=8, width=12)
    assert out.shape == (1, 1, 8, 12)
    assert torch.allclose(out, torch.full_like(out, 10.0), atol=1e-3)


def naive_concat(left, right, num_disp):
    b, c, h, w = left.shape
    out = torch.zeros(b, 2 * c, num_disp, h, w)
    for d in range(num_disp):
        for x in range(d, w):
            out[:, :c, d, :, x] = left[:, :, :, x]
            out[:, c:, d, :, x] = right[:, :, :, x - d]
    return out


def naive_groupwise(left, right, num_disp, groups):
    b, c, h, w = left.shape
    out = torch.zeros(b, groups, num_disp, h, w)
    for d in range(num_disp):
        for x in range(d, w):
            prod = left[:, :, :, x] * right[:, :, :, x - d]
            out[:, :, d, :, x] = prod.view(b, groups, c // groups, h).mean(2)
    return out


def naive_correlation(left, right, radius):
    b, c, h, w = left.shape
    out = torch.zeros(b, 2 * radius + 1, h, w)
    for k in range(2 * radius + 1):
        for x in range(w):
            xr = x + k - radius
            if 0 <= xr < w:
                out[:, k, :, x] = (left[:, :, :, x] * right[:, :, :, xr]).mean(1)
    return out


@pytest.mark.parametrize("width", [11, 12])  # one column block (11 is prime), or two of 6
def test_cost_volumes_against_loops(width):
    g = torch.Generator().manual_seed(3)
    left = torch.randn(2, 8, 3, width, generator=g)
    right = torch.randn(2, 8, 3, width, generator=g)
    torch.testing.assert_close(common.concat_volume(left, right, 5), naive_concat(left, right, 5))
    expected = naive_groupwise(left, right, 5, 4)
    torch.testing.assert_close(common.groupwise_correlation_volume(left, right, 5, 4), expected)
    # Tiny chunks: one group at a time gives the same.
    torch.testing.assert_close(
        common.groupwise_correlation_volume(left, right, 5, 4, chunk_elements=1), expected)
    expected = naive_correlation(left, right, 3)
    torch.testing.assert_close(common.horizontal_correlation(left, right, 3), expected)
    torch.testing.assert_close(
        common.horizontal_correlation(left, right, 3, chunk_elements=1), expected)
    # Radius wider than the image: the far offsets read only zeros.
    wide = common.horizontal_correlation(left, right, 13)
    torch.testing.assert_close(wide, naive_correlation(left, right, 13))
    assert wide[:, 0].abs().max() == 0 and wide[:, -1].abs().max() == 0


def test_cost_volumes_pass_gradients():
    # Sum of the concatenation volume: left[x] counts once per d <= x, right[x] once per
    # d with x + d < W (D = 3, W = 6).
    left = torch.randn(1, 4, 2, 6, requires_grad=True)
    right = torch.randn(1, 4, 2, 6, requires_grad=True)
    common.concat_volume(left, right, 3).sum().backward()
    assert left.grad[0, 1, 1].tolist() == [1.0, 2.0, 3.0, 3.0, 3.0, 3.0]
    assert right.grad[0, 2, 0].tolist() == [3.0, 3.0, 3.0, 3.0, 2.0, 1.0]
    # The chunked correlations back-propagate like the loops.
    weights = torch.randn(1, 2, 3, 2, 6)
    ours = torch.autograd.grad((common.groupwise_correlation_volume(
        left, right, 3, 2, chunk_elements=1) * weights).sum(), (left, right))
    loops = torch.autograd.grad((naive_groupwise(left, right, 3, 2) * weights).sum(),
                                (left, right))
    for a, b in zip(ours, loops):
        torch.testing.assert_close(a, b)
    weights = torch.randn(1, 5, 2, 6)
    ours = torch.autograd.grad((common.horizontal_correlation(
        left, right, 2, chunk_elements=1) * weights).sum(), (left, right))
    loops = torch.autograd.grad((naive_correlation(left, right, 2) * weights).sum(),
                                (left, right))
    for a, b in zip(ours, loops):
        torch.testing.assert_close(a, b)


def test_warping_by_hand():
    image = torch.tensor([[[[1.0, 2.0, 3.0, 4.0, 5.0]] * 3]])  # 1 x 1 x 3 x 5, rows alike
    # align_corners=True: exactly image[x - d], zeros outside.
    one = common.image_warp(image, torch.ones(1, 1, 3, 5))
    assert one[0, 0].tolist() == [[0.0, 1.0, 2.0, 3.0, 4.0]] * 3
    half = common.image_warp(image, torch.full((1, 1, 3, 5), 1.5))
    assert torch.allclose(half[0, 0], torch.tensor([[0.0, 0.5, 1.5, 2.5, 3.5]] * 3))
    negative = common.image_warp(image, torch.full((1, 1, 3, 5), -2.0))
    assert negative[0, 0].tolist() == [[3.0, 4.0, 5.0, 0.0, 0.0]] * 3
    # align_corners=False with the same normalisation (the authors' code on PyTorch >= 1.3):
    # x lands on (x - d) * 5/4 - 1/2 and y on y * 3/2 - 1/2. With d = 0: columns -0.5, 0.75,
    # 2, 3.25, 4.5 -> 0.5, 1.75, 3, 4.25, 2.5 (half a pixel of zeros at both ends); rows
    # -0.5, 1, 2.5 -> 0.5, 1, 0.5 of that.
    shifted = common.image_warp(image, torch.zeros(1, 1, 3, 5), align_corners=False)
    row = torch.tensor([0.5, 1.75, 3.0, 4.25, 2.5])
    assert torch.allclose(shifted[0, 0], torch.stack([0.5 * row, row, 0.5 * row]))
    # Per-pixel disparities and several channels.
    two = image.repeat(2, 2, 1, 1)
    disparity = torch.tensor([0.0, 1.0, 2.0, 1.0, 0.0]).view(1, 1, 1, 5).repeat(2, 1, 3, 1)
    out = common.image_warp(two, disparity)
    assert out.shape == (2, 2, 3, 5) and out[1, 1, 2].tolist() == [1.0, 1.0, 1.0, 3.0, 5.0]


def test_clamped_pooling_is_the_original_where_it_fits():
    x = torch.randn(1, 2, 70, 130)
    torch.testing.assert_close(ClampedAvgPool(64)(x), F.avg_pool2d(x, 64, 64))
    small = torch.randn(1, 2, 12, 40)
    assert torch.allclose(ClampedAvgPool(16)(small),
                          F.avg_pool2d(small, (12, 16), (12, 16)))
    assert torch.allclose(ClampedAvgPool(64)(small), small.mean((2, 3), keepdim=True))


# -- export ---------------------------------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
def test_torchscript_export_matches_eager(name, tmp_path):
    net = build(name).train()
    left, right = random_pair(1, *SIZE[name])
    # torch.jit.trace's own check costs a forward pass: run it once, on the cheapest network.
    path = export_torchscript(net, tmp_path / "sub" / f"{name}.pt", (left, right),
                              check_trace=name == "stereodepth")
    assert net.training  # the caller's mode is restored
    assert [p.name for p in path.parent.iterdir()] == [f"{name}.pt"]  # no temporary left
    loaded = torch.jit.load(str(path))
    with torch.no_grad():
        expected = net.eval()(left, right)
        got = loaded(left, right)
    assert len(got) == 1
    torch.testing.assert_close(got[0], expected[0])


def test_onnx_export_says_what_is_missing(tmp_path):
    import importlib.util

    if importlib.util.find_spec("onnx") is not None:
        pytest.skip("onnx is installed here")
    with pytest.raises(ModuleNotFoundError, match="pip install onnx"):
        export_onnx(build("stereodepth"), tmp_path / "s.onnx", random_pair())
    assert not (tmp_path / "s.onnx").exists()


def test_conv3d_takes_onednn_for_a_batch_of_one_with_the_same_results():
    from torch.profiler import profile

    from revlight.backbones.common import Conv3d

    torch.manual_seed(0)
    ours = Conv3d(8, 8, 3, padding=1, bias=True)
    plain = torch.nn.Conv3d(8, 8, 3, padding=1, bias=True)
    plain.load_state_dict(ours.state_dict())
    x = torch.randn(1, 8, 6, 10, 12, requires_grad=True)  # 1 x 8 x 6 x 10 = 480: the slow path
    with profile() as prof:
        y = ours(x)
    kernels = {e.name for e in prof.events()}
    assert "aten::mkldnn_convolution" in kernels and "aten::slow_conv3d_forward" not in kernels
    with profile() as prof:
        y0 = plain(x)
    assert "aten::slow_conv3d_forward" in {e.name for e in prof.events()}  # what it replaces
    torch.testing.assert_close(y, y0, rtol=1e-5, atol=1e-5)
    grads = torch.autograd.grad(y.square().sum(), (x, ours.weight, ours.bias))
    grads0 = torch.autograd.grad(y0.square().sum(), (x, plain.weight, plain.bias))
    for g, g0 in zip(grads, grads0):
        torch.testing.assert_close(g, g0, rtol=1e-4, atol=1e-4)
    traced = torch.jit.trace(ours, (x.detach(),))  # traced: PyTorch's own convolution
    assert "mkldnn_convolution" not in str(traced.graph)
    torch.testing.assert_close(traced(x.detach()), y0.detach(), rtol=1e-5, atol=1e-5)
