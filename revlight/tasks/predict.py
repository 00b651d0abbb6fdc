"""``task=predict``: disparities of a trained stereo network, for a pair of files or a dataset.

Reads ``ckpt=PATH`` (a ``task=train_stereo`` checkpoint, or the authors' released weights /
a state_dict, then with ``backbone=NAME`` naming the network) and either ``left=FILE
right=FILE`` or the ``data`` split. Each pair is padded on the top and right to the network's
multiple and the prediction cropped back; writes ``output_dir/predictions/<id>.png`` (16-bit,
disparity x 256) atomically, and with ``task.save_viz`` the KITTI colour map as
``output_dir/viz/<id>.png``. Frames whose prediction exists are kept unless
``task.overwrite``.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import torch
from omegaconf import OmegaConf

from revlight.data import io
from revlight.data.datasets.base import size_error
from revlight.data.io import DataError
from revlight.tasks.common import output_dir, progress
from revlight.tasks.proxies import resolve_device

log = logging.getLogger("revlight")


def load_model(cfg: Any) -> torch.nn.Module:
    """The backbone of ``cfg.ckpt`` in eval mode: a revlight checkpoint names its network;
    other formats take the ``backbone`` config's."""
    from revlight.backbones.loading import backbone_from_checkpoint, read_checkpoint

    if cfg.get("ckpt") is None:
        raise DataError(Path("."), "this task needs ckpt=PATH (a train_stereo checkpoint or "
                                   "released weights with backbone=NAME)")
    path = Path(cfg.ckpt)
    checkpoint = read_checkpoint(path)
    hparams = checkpoint.get("hyper_parameters") if isinstance(checkpoint, dict) else None
    if isinstance(hparams, dict) and isinstance(hparams.get("backbone"), dict):
        params = dict(hparams["backbone"])
    elif cfg.get("backbone") is not None:
        params = OmegaConf.to_container(cfg.backbone, resolve=True)
    else:
        raise DataError(path, "does not say which network it holds: add backbone=NAME")
    name = params.pop("name")
    return backbone_from_checkpoint(name, checkpoint, path, **params)


def _to_tensor(image: Any) -> torch.Tensor:
    return torch.from_numpy(image).permute(2, 0, 1)[None].contiguous()


def file_pair(left: str, right: str) -> Iterator[tuple[str, torch.Tensor, torch.Tensor]]:
    """The one pair ``left`` / ``right`` (files), checked for equal sizes."""
    left_image, right_image = io.read_image(left), io.read_image(right)
    if left_image.shape != right_image.shape:
        raise size_error(Path(right), right_image.shape,
                         f"the left image {left} ({left_image.shape[1]}x{left_image.shape[0]})")
    yield Path(left).stem, _to_tensor(left_image), _to_tensor(right_image)


def dataset_pairs(dataset: Any) -> Iterator[tuple[str, torch.Tensor, torch.Tensor]]:
    """``(id, left, right)`` of every frame of ``dataset``, images 1 x 3 x H x W."""
    for i in range(len(dataset)):
        sample = dataset[i]
        yield sample["meta"]["id"], sample["left"][None], sample["right"][None]


def write_predictions(model: torch.nn.Module, pairs: Any, total: int, out: Path,
                      device: torch.device, save_viz: bool = False,
                      overwrite: bool = False) -> tuple[int, int]:
    """Predict every pair into ``out/predictions/<id>.png`` (resumable); returns the numbers
    of predictions written and kept from an earlier run."""
    from revlight.backbones.module import predict_pair

    folder = out / "predictions"
    written = kept = 0
    with torch.no_grad():
        for sample_id, left, right in progress(pairs, total, "predict"):
            path = folder / f"{sample_id}.png"
            if path.is_file() and not overwrite:
                kept += 1
                continue
            disparity = predict_pair(model, left.to(device), right.to(device))[0, 0].float().cpu().numpy()
            io.write_disparity(path, disparity)
            if save_viz:
                from revlight.viz import colorize_disparity

                io.write_image(out / "viz" / f"{sample_id}.png", colorize_disparity(disparity))
            written += 1
    return written, kept


def predict(cfg: Any) -> dict[str, Any]:
    """The task: predictions of ``ckpt`` for ``left``/``right`` or for ``data``."""
    out = output_dir(cfg)
    device = resolve_device(cfg.task.device)
    if (cfg.get("left") is None) != (cfg.get("right") is None):
        raise ValueError("give both left=FILE and right=FILE, or neither (to predict data)")
    model = load_model(cfg).to(device)
    if cfg.get("left") is not None:
        pairs, total = file_pair(cfg.left, cfg.right), 1
    else:
        from revlight.data.module import dataset_from_config

        dataset = dataset_from_config(cfg.data)
        pairs, total = dataset_pairs(dataset), len(dataset)
    written, kept = write_predictions(model, pairs, total, out, device, bool(cfg.task.save_viz),
                                      bool(cfg.task.overwrite))
    print(f"{written} prediction(s) written, {kept} kept, in {out / 'predictions'}")
    return {"predictions": str(out / "predictions"), "written": written, "kept": kept}
