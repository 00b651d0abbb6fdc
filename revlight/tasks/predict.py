"""``task=predict``: disparities of a trained stereo network, for a pair of files or a dataset.

Reads ``ckpt=PATH`` (a ``task=train_stereo`` checkpoint, or the authors' released weights /
a state_dict, then with ``backbone=NAME`` naming the network) and either ``left=FILE
right=FILE`` or the ``data`` split. Each pair is padded on the top and right to the network's
multiple and the prediction cropped back; writes ``output_dir/predictions/<id>.png`` (16-bit,
disparity x 256; ``task.format=pfm``: ``<id>.pfm``, float32) atomically, and with
``task.save_viz`` the frame's sheet as ``output_dir/viz/<id>.png`` (on one scale: the
network's ``max_disp``). Frames whose prediction exists are kept unless ``task.overwrite``.
With ``task.submission=true`` it also writes ``output_dir/submission.zip``, the KITTI
benchmark's upload (``disp_0/<id>.png``: Table 6). It runs in Lightning's predict loop
(``revlight.tasks.frames``): ``trainer=ddp trainer.devices=N`` split the frames between
processes.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import torch

from revlight.data import io
from revlight.data.datasets.base import size_error
from revlight.data.io import DataError
from revlight.tasks.common import load_model, output_dir
from revlight.tasks.frames import FrameModule, predict_frames
from revlight.tasks.folder_scoring import save_frame_viz, viz_scale
from revlight.tasks.claim import Made, made_of

log = logging.getLogger("revlight")


def _to_tensor(image: Any) -> torch.Tensor:
    return torch.from_numpy(image).permute(2, 0, 1).contiguous()


def file_pair(left: str, right: str) -> list[dict[str, Any]]:
    """The one pair ``left`` / ``right`` (files) as a frame, checked for equal sizes."""
    left_image, right_image = io.read_image(left), io.read_image(right)
    if left_image.shape != right_image.shape:
        raise size_error(Path(right), right_image.shape,
                         f"the left image {left} ({left_image.shape[1]}x{left_image.shape[0]})")
    return [{"left": _to_tensor(left_image), "right": _to_tensor(right_image),
             "meta": {"id": Path(left).stem}}]


#: ``task.format``: the files predictions are written as.
FORMATS = ("png", "pfm")


class PredictModule(FrameModule):
    """The predict step of ``task=predict``: one pair -> ``predictions/<id>.png``.

    Args:
        model: the stereo network (eval mode).
        out: the task's output folder.
        save_viz: also write the frame's sheet, ``viz/<id>.png`` (image, ground truth and error
            where the frame has them, prediction, colour bar from 0 to ``viz_max_disp`` px).
        overwrite: recompute frames whose prediction exists.
        viz_max_disp: the sheets' fixed scale (px).
        file_format: ``png`` (KITTI 16-bit, x 256) or ``pfm`` (float32, any value).
    """

    def __init__(self, model: torch.nn.Module, out: Path, save_viz: bool = False,
                 overwrite: bool = False, viz_max_disp: float = 192.0,
                 file_format: str = "png") -> None:
        super().__init__()
        if file_format not in FORMATS:
            raise ValueError(f"task.format must be one of {', '.join(FORMATS)}, got "
                             f"{file_format!r}")
        self.suffix = f".{file_format}"
        self.model, self.out, self.save_viz, self.overwrite = model.eval(), out, save_viz, overwrite
        self.viz_max_disp = float(viz_max_disp)

    def predict_step(self, batch: dict[str, Any], batch_idx: int) -> dict[str, Any]:
        from revlight.backbones.module import predict_pair

        sample_id = batch["meta"]["id"][0]
        path = self.out / "predictions" / f"{sample_id}{self.suffix}"
        if path.is_file() and not self.overwrite:
            return {"id": sample_id, "done": False}
        disparity = predict_pair(self.model, batch["left"], batch["right"])
        io.write_disparity(path, disparity[0, 0].float().cpu().numpy())
        if self.save_viz:
            save_frame_viz(self.out / "viz" / f"{sample_id}.png", batch, disparity,
                           self.viz_max_disp)
        return {"id": sample_id, "done": True}


@made_of(Made(keys=("data", "backbone", "task.format"),
              files=("ckpt", "left", "right")))
def predict(cfg: Any) -> dict[str, Any] | None:
    """The task: predictions of ``ckpt`` for ``left``/``right`` or for ``data``."""
    out = output_dir(cfg)
    if (cfg.get("left") is None) != (cfg.get("right") is None):
        raise ValueError("give both left=FILE and right=FILE, or neither (to predict data)")
    model = load_model(cfg)
    if cfg.get("left") is not None:
        frames: Any = file_pair(cfg.left, cfg.right)
    else:
        from revlight.data.module import dataset_from_config

        frames = dataset_from_config(cfg.data)
    module = PredictModule(model, out, bool(cfg.task.save_viz), bool(cfg.task.overwrite),
                           viz_scale(cfg, model), str(cfg.task.format))
    trainer, _, (written, kept) = predict_frames(cfg, module, frames, out, "predict")
    if not trainer.is_global_zero:
        return None
    print(f"{written} prediction(s) written, {kept} kept, in {out / 'predictions'}")
    result = {"predictions": str(out / "predictions"), "written": written, "kept": kept}
    if cfg.task.get("submission"):
        if module.suffix != ".png":
            raise ValueError("task.submission=true needs task.format=png (the benchmark's "
                             "16-bit PNGs)")
        ids = list(getattr(frames, "ids", None) or [f["meta"]["id"] for f in frames])
        result["submission"] = str(write_submission(out / "predictions", ids,
                                                    out / "submission.zip"))
        print(f"submission for the KITTI server: {result['submission']} (disp_0/, {len(ids)} "
              f"maps)")
    return result


def write_submission(predictions: Path, ids: list[str], path: Path) -> Path:
    """The KITTI stereo benchmark's upload, atomically: a zip of ``disp_0/<id>.png`` (16-bit,
    disparity x 256), one per frame of ``ids``, the Table 6 evaluation's input.

    Raises:
        DataError: a frame has no prediction.
    """
    import os
    import zipfile

    missing = [i for i in ids if not (predictions / f"{i}.png").is_file()]
    if missing:
        raise DataError(predictions / f"{missing[0]}.png", f"no prediction, and "
                                                           f"{len(missing) - 1} more missing")
    tmp = path.with_name(f".{path.name}.tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_STORED) as archive:
        for sample_id in ids:
            archive.write(predictions / f"{sample_id}.png", f"disp_0/{sample_id}.png")
    os.replace(tmp, path)
    return path
