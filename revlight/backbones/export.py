"""Export a backbone for deployment: TorchScript (always available) or ONNX (needs ``onnx``).

Both export the network in eval mode (one output, the finest map) and write atomically: the
file appears complete or not at all. The model's own train/eval mode is restored afterwards.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import os
import tempfile
import warnings
from collections.abc import Iterator, Sequence
from typing import Any
from pathlib import Path

import torch
from torch import Tensor, nn

from revlight.data.io import atomic_write_bytes


@contextlib.contextmanager
def _eval_mode(model: nn.Module) -> Iterator[nn.Module]:
    was_training = model.training
    model.eval()
    try:
        with torch.no_grad():
            yield model
    finally:
        model.train(was_training)


def export_torchscript(
    model: nn.Module, path: str | os.PathLike, example_inputs: Sequence[Tensor],
    check_trace: bool = True,
) -> Path:
    """Save ``model`` (in eval mode) as traced TorchScript.

    Tracing records the operations run on ``example_inputs``; sizes computed from the input
    shape (pooling windows, upsampling targets) are fixed to the example's, so trace with the
    size the exported network will see (e.g. 1 x 3 x 384 x 1280 for KITTI). The backbones are
    traced, not scripted: their Python (annotations, ``getattr`` over layer names) is outside
    TorchScript's subset, and tracing needs none of it.

    Args:
        model: a backbone (any nn.Module).
        path: the ``.pt`` file to write.
        example_inputs: ``(left, right)``, each B x 3 x H x W.
        check_trace: re-run the traced graph on the example and compare it with the eager
            output (``torch.jit.trace``'s check; one more forward pass).

    Returns:
        The path written. Load it with ``torch.jit.load(path)``.
    """
    with _eval_mode(model):
        with warnings.catch_warnings():
            # The traced graph is specialised to the example's size, as documented.
            warnings.simplefilter("ignore", torch.jit.TracerWarning)
            traced = torch.jit.trace(model, tuple(example_inputs), strict=False,
                                     check_trace=check_trace)
        buffer = io.BytesIO()
        torch.jit.save(traced, buffer)
    return atomic_write_bytes(path, buffer.getvalue())


def dynamic_sizes(model: nn.Module, max_size: int = 4096) -> dict[str, dict[int, Any]]:
    """``torch.export`` dynamic shapes for a backbone's ``left`` and ``right``: H and W any
    multiple of its ``multiple`` from its ``export_min_size`` (the smallest side its graph
    holds for, without the small-input branches some networks take) up to ``max_size``."""
    multiple = int(getattr(model, "multiple", 64))
    low = -(-int(getattr(model, "export_min_size", multiple)) // multiple)
    high = max(max_size // multiple, low + 1)
    blocks_h = torch.export.Dim("height_blocks", min=low, max=high)
    blocks_w = torch.export.Dim("width_blocks", min=low, max=high)
    sizes = {2: multiple * blocks_h, 3: multiple * blocks_w}
    return {"left": sizes, "right": dict(sizes)}


def export_onnx(
    model: nn.Module, path: str | os.PathLike, example_inputs: Sequence[Tensor],
    opset_version: int = 18, dynamo: bool = True, dynamic: bool = False,
) -> Path:
    """Save ``model`` (in eval mode) as ONNX, inputs ``left``, ``right``, output ``disparity``.

    Args:
        model: a backbone.
        path: the ``.onnx`` file to write.
        example_inputs: ``(left, right)``, each B x 3 x H x W (the exported size).
        opset_version: the ONNX opset (18 at least with ``dynamo``: the exporter writes 18).
        dynamo: PyTorch's dynamo-based exporter (needs ``onnxscript`` too), which exports
            every backbone; False: the older TorchScript-based one (Stereodepth and iResNet
            only, opset 17 where asked).
        dynamic: with the dynamo exporter, a graph for any H and W of :func:`dynamic_sizes`
            instead of the example's alone.

    Returns:
        The path written.

    Raises:
        ModuleNotFoundError: ``onnx`` (or, with ``dynamo``, ``onnxscript``) is not installed;
            revlight does not depend on it: ``pip install onnx``.
    """
    dynamo = dynamo or dynamic
    needed = ["onnx"] + (["onnxscript"] if dynamo else [])
    absent = [name for name in needed if importlib.util.find_spec(name) is None]
    if absent:
        raise ModuleNotFoundError(
            f"ONNX export needs the package(s) {', '.join(absent)}, which revlight does not "
            f"install; run `pip install {' '.join(absent)}` (or use export_torchscript)",
            name=absent[0],
        )
    # The exporters write to a path: a private temporary one, then one atomic write.
    with tempfile.TemporaryDirectory(prefix="revlight-onnx-") as folder:
        tmp = Path(folder) / "model.onnx"
        with _eval_mode(model):
            kwargs: dict[str, Any] = {"external_data": False} if dynamo else {}
            if dynamo:
                opset_version = max(opset_version, 18)
            if dynamic:
                kwargs["dynamic_shapes"] = dynamic_sizes(model)
            torch.onnx.export(model, tuple(example_inputs), tmp, input_names=["left", "right"],
                              output_names=["disparity"], opset_version=opset_version,
                              dynamo=dynamo, **kwargs)
        return atomic_write_bytes(path, tmp.read_bytes())
