"""task=export: a checkpoint's backbone as TorchScript or ONNX, equal to the eager network."""

from __future__ import annotations

import json

import pytest
import torch

import revlight
from revlight.app import run
from revlight.backbones.loading import load_backbone


@pytest.fixture(scope="module")
def released(tmp_path_factory):
    """Stereodepth weights in the authors' release format (DataParallel names)."""
    torch.manual_seed(0)
    net = revlight.build("backbone", "stereodepth", max_disp=48)
    path = tmp_path_factory.mktemp("export") / "released.tar"
    torch.save({"epoch": 1, "state_dict": {f"module.{k}": v for k, v in net.state_dict().items()}},
               path)
    return path


def export(path, out, *overrides):
    return run(revlight.compose(["task=export", f"ckpt={path}", "backbone=stereodepth",
                                 "backbone.max_disp=48", "task.height=60", "task.width=100",
                                 f"output_dir={out}", *overrides]))


def test_torchscript_export_equals_the_eager_network(released, tmp_path):
    record = export(released, tmp_path)
    # 60 x 100 rounds up to Stereodepth's multiple of 32
    assert record["input"] == [1, 3, 64, 128] and record["format"] == "torchscript"
    assert json.loads((tmp_path / "export.json").read_text()) == record
    assert record["max_abs_diff"] is not None and record["max_abs_diff"] < 1e-4
    loaded = torch.jit.load(str(tmp_path / "model.pt"))
    eager = load_backbone("stereodepth", released, max_disp=48)
    left, right = torch.rand(1, 3, 64, 128), torch.rand(1, 3, 64, 128)  # not the traced pair
    with torch.no_grad():
        torch.testing.assert_close(loaded(left, right)[-1], eager(left, right)[-1])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["export.json", "model.pt"]


def test_onnx_export_equals_the_eager_network(released, tmp_path):
    pytest.importorskip("onnx")
    onnxruntime = pytest.importorskip("onnxruntime")
    record = export(released, tmp_path, "task.format=onnx")
    assert record["max_abs_diff"] < 1e-4
    session = onnxruntime.InferenceSession(str(tmp_path / "model.onnx"),
                                           providers=["CPUExecutionProvider"])
    left, right = torch.rand(1, 3, 64, 128), torch.rand(1, 3, 64, 128)
    (got,) = session.run(None, {"left": left.numpy(), "right": right.numpy()})
    eager = load_backbone("stereodepth", released, max_disp=48)
    with torch.no_grad():
        torch.testing.assert_close(torch.from_numpy(got), eager(left, right)[-1],
                                   rtol=1e-4, atol=1e-4)


def test_export_errors(released, tmp_path):
    with pytest.raises(ValueError, match="task.format='tflite' is not one of torchscript, onnx"):
        export(released, tmp_path, "task.format=tflite")
    with pytest.raises(revlight.data.io.DataError, match="no such checkpoint file"):
        export(tmp_path / "missing.ckpt", tmp_path)
    assert not (tmp_path / "model.pt").exists()


#: Construction keywords of the dynamic export's networks: RAFT-Stereo's updates are unrolled in
#: the graph, so 2 of them keep its export short (the same graph repeated 32 times otherwise).
EXPORTED = {"stereodepth": {}, "psmnet": {}, "gwcnet": {}, "iresnet": {},
            "raftstereo": {"iters": 2}}


@pytest.mark.parametrize("name", sorted(EXPORTED))
def test_dynamic_onnx_export_matches_eager_at_any_size(name, tmp_path):
    pytest.importorskip("onnxscript")
    onnxruntime = pytest.importorskip("onnxruntime")
    from revlight.backbones.export import export_onnx

    torch.manual_seed(0)
    net = revlight.build("backbone", name, max_disp=16, **EXPORTED[name]).eval()
    size = getattr(net, "export_min_size", 2 * net.multiple)
    example = (torch.rand(1, 3, size, size), torch.rand(1, 3, size, size))
    export_onnx(net, tmp_path / "m.onnx", example, dynamic=True)
    session = onnxruntime.InferenceSession(str(tmp_path / "m.onnx"),
                                           providers=["CPUExecutionProvider"])
    m = net.multiple
    for height, width in ((size, size), (size + m, size + 3 * m)):  # one graph, two sizes
        left, right = torch.rand(1, 3, height, width), torch.rand(1, 3, height, width)
        (got,) = session.run(None, {"left": left.numpy(), "right": right.numpy()})
        with torch.no_grad():
            eager = net(left, right)[-1]
        assert got.shape == (1, 1, height, width)
        assert float((torch.from_numpy(got) - eager).abs().max()) < 1e-3  # px


def test_dynamic_onnx_export_task_records_both_sizes(released, tmp_path):
    pytest.importorskip("onnxscript")
    pytest.importorskip("onnxruntime")
    record = export(released, tmp_path, "task.format=onnx", "task.dynamic=true")
    assert record["dynamic"] and record["max_abs_diff"] < 1e-3
    assert record["checked_sizes"] == [[64, 128], [96, 192]]


def _onnx_matches(session, net, height: int, width: int, seed: int = 1) -> float:
    """The share of pixels where the ONNX graph gives the eager network's disparity within
    0.01 px, on a random pair of ``height x width`` (an untrained network's matching costs
    nearly tie here and there, so a few pixels may pick the other candidate)."""
    generator = torch.Generator().manual_seed(seed)
    left, right = (torch.rand(1, 3, height, width, generator=generator) for _ in "lr")
    assert sorted(i.name for i in session.get_inputs()) == ["left", "right"]
    (got,) = session.run(None, {"left": left.numpy(), "right": right.numpy()})
    with torch.no_grad():
        eager = net(left, right)[-1]
    assert got.shape == (1, 1, height, width)
    return float(((torch.from_numpy(got) - eager).abs() < 0.01).float().mean())


def test_gwcnet_exports_to_onnx_at_its_default_max_disp(tmp_path):
    pytest.importorskip("onnxscript")
    onnxruntime = pytest.importorskip("onnxruntime")
    torch.manual_seed(0)
    net = revlight.build("backbone", "gwcnet")  # max_disp 192
    path = tmp_path / "gwcnet.tar"
    torch.save({"state_dict": {f"module.{k}": v for k, v in net.state_dict().items()}}, path)
    record = run(revlight.compose(["task=export", f"ckpt={path}", "backbone=gwcnet",
                                   "backbone.max_disp=192", "task.format=onnx",
                                   "task.height=128", "task.width=256",
                                   f"output_dir={tmp_path / 'out'}"]))
    assert record["input"] == [1, 3, 128, 256]
    session = onnxruntime.InferenceSession(str(tmp_path / "out" / "model.onnx"),
                                           providers=["CPUExecutionProvider"])
    assert _onnx_matches(session, net.eval(), 128, 256) > 0.999


@pytest.mark.slow
@pytest.mark.parametrize("name", ["stereodepth", "psmnet", "gwcnet", "iresnet"])
def test_onnx_export_at_kitti_sizes_static_and_dynamic(name, tmp_path):
    pytest.importorskip("onnxscript")
    onnxruntime = pytest.importorskip("onnxruntime")
    from revlight.backbones.export import export_onnx

    torch.manual_seed(0)
    net = revlight.build("backbone", name).eval()  # its default max_disp (192)
    up = lambda v: -(-v // net.multiple) * net.multiple  # noqa: E731 (as task=export rounds)
    kitti = (384, up(1248))  # iResNet's multiple of 64 takes 384 x 1280
    sessions = {}
    for label, (height, width), dynamic in (("256", (256, 512), False),
                                            ("384", kitti, False),
                                            ("any", (256, 512), True)):
        example = (torch.rand(1, 3, height, width), torch.rand(1, 3, height, width))
        export_onnx(net, tmp_path / f"{label}.onnx", example, dynamic=dynamic)
        sessions[label] = onnxruntime.InferenceSession(str(tmp_path / f"{label}.onnx"),
                                                       providers=["CPUExecutionProvider"])
    assert _onnx_matches(sessions["256"], net, 256, 512) > 0.999
    assert _onnx_matches(sessions["384"], net, *kitti) > 0.999
    for height, width in ((256, 512), kitti):  # one graph, both sizes
        assert _onnx_matches(sessions["any"], net, height, width) > 0.999
