"""``task=export``: a trained backbone as TorchScript (``model.pt``) or ONNX (``model.onnx``).

Reads ``ckpt=PATH`` the way ``task=predict`` does (a ``task=train_stereo`` checkpoint, or the
authors' weights with ``backbone=NAME``) and writes ``output_dir/model.<ext>`` atomically,
plus ``output_dir/export.json`` (network, format, input size, the check's result). The graph
is traced at ``task.height x task.width`` (rounded up to the network's multiple): feed it pairs
padded to that size, as ``task=predict`` pads. With ``task.check`` the exported file is loaded
back and run beside the eager network on a random pair; the largest difference is printed and
recorded (ONNX is checked with onnxruntime where installed).

TorchScript exports all four backbones, and so does ONNX, through PyTorch's dynamo-based
exporter (``task.exporter=dynamo``, the default; opset 18, needs ``onnxscript``): a graph of
the export size, or with ``task.dynamic=true`` one graph for any height and width (multiples
of the network's multiple, from its ``export_min_size``), checked at the export size and at a
second one (their correlation volumes take a blocking-free path while ``torch.export`` traces
them, ``revlight.backbones.common``). ``task.exporter=torchscript`` takes PyTorch's older
TorchScript-based ONNX exporter (opset 17), which exports Stereodepth and iResNet only:
PSMNet fails in it (its cost volume's ``unfold``), GwcNet's graph loses its right input, and
iResNet's output is off by up to 0.7 px (its warping). An export that fails is one line
naming the network and the exporter's error.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from typing import Any

import torch

from revlight.data.io import atomic_write_text
from revlight.tasks.common import load_model, output_dir

FORMATS = {"torchscript": "pt", "onnx": "onnx"}


def _round_up(value: int, multiple: int) -> int:
    return -(-int(value) // multiple) * multiple


def _run_exported(path: Path, fmt: str, left: torch.Tensor, right: torch.Tensor) -> torch.Tensor | None:
    """The exported file's output on ``(left, right)``; None where no runtime is installed."""
    if fmt == "torchscript":
        loaded = torch.jit.load(str(path), map_location="cpu")
        with torch.no_grad():
            out = loaded(left, right)
        return out[-1] if isinstance(out, (list, tuple)) else out
    if importlib.util.find_spec("onnxruntime") is None:
        return None
    import onnxruntime

    session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    inputs = sorted(i.name for i in session.get_inputs())
    if inputs != ["left", "right"]:
        raise ValueError(f"the exported ONNX graph {path} takes inputs {inputs}, not left and "
                         f"right: the exporter lost part of the network; use "
                         f"task.exporter=dynamo or task.format=torchscript")
    (out, *_) = session.run(None, {"left": left.numpy(), "right": right.numpy()})
    return torch.from_numpy(out)


def export(cfg: Any) -> dict[str, Any]:
    """The task: export ``ckpt``'s backbone; returns what ``export.json`` records."""
    from revlight.backbones.export import export_onnx, export_torchscript

    fmt = str(cfg.task.format)
    if fmt not in FORMATS:
        raise ValueError(f"task.format={fmt!r} is not one of {', '.join(FORMATS)}")
    out = output_dir(cfg)
    model = load_model(cfg).cpu().eval()
    multiple = int(getattr(model, "multiple", 64))
    size = (_round_up(cfg.task.height, multiple), _round_up(cfg.task.width, multiple))
    generator = torch.Generator().manual_seed(int(cfg.seed))
    left, right = (torch.rand(int(cfg.task.batch), 3, *size, generator=generator) for _ in "lr")
    path = out / f"model.{FORMATS[fmt]}"
    if fmt == "torchscript":
        export_torchscript(model, path, (left, right), check_trace=False)
    else:
        try:
            export_onnx(model, path, (left, right), dynamic=bool(cfg.task.dynamic),
                        dynamo=str(cfg.task.get("exporter", "dynamo")) == "dynamo")
        except ModuleNotFoundError:
            raise
        except Exception as exc:  # the exporter's own error, whatever its type: one line
            raise ValueError(
                f"ONNX export of {type(model).__name__} failed ({type(exc).__name__}: "
                f"{str(exc).splitlines()[0][:300]}); task.format=torchscript exports every "
                f"backbone") from exc
    dynamic = fmt == "onnx" and bool(cfg.task.dynamic)
    record: dict[str, Any] = {"file": str(path), "format": fmt, "network": type(model).__name__,
                              "input": [int(cfg.task.batch), 3, *size], "dynamic": dynamic,
                              "max_abs_diff": None}
    if cfg.task.check:
        # a dynamic graph is checked at a second size too
        sizes = [size] + ([(size[0] + multiple, size[1] + 2 * multiple)] if dynamic else [])
        diffs = []
        for h, w in sizes:
            pair = [torch.rand(int(cfg.task.batch), 3, h, w, generator=generator) for _ in "lr"]
            with torch.no_grad():
                eager = model(*pair)[-1]
            exported = _run_exported(path, fmt, *pair)
            if exported is None:
                print("check skipped: onnxruntime is not installed (pip install onnxruntime)")
                break
            diffs.append(float((exported.reshape(eager.shape) - eager).abs().max()))
            print(f"{h} x {w}: exported and eager outputs differ by at most {diffs[-1]:.3g} px")
        if diffs:
            record["max_abs_diff"] = max(diffs)
            record["checked_sizes"] = [list(s) for s in sizes[:len(diffs)]]
    atomic_write_text(out / "export.json", json.dumps(record, indent=2) + "\n")
    shape = "any H and W (multiples of its multiple)" if dynamic else f"{size[0]} x {size[1]}"
    print(f"{record['network']} exported as {fmt} for {shape} inputs: {path}")
    return record
