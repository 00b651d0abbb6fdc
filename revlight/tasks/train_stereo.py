"""``task=train_stereo``: train a stereo backbone on proxies.

Reads ``data`` (the training split), ``backbone``, ``loss`` (``proxy`` or ``photo``) and the
supervision: ``proxies=DIR`` (a folder of ``<id>.png``: traditional, consensus or LiDAR
proxies written by an earlier task; ``proxies_right=DIR`` adds right-view proxies, which the
flip-and-swap augmentation needs) or, without files, the ``proxy`` source computed per batch
(``proxy=gt``, ``proxy=lidar``, or a matcher and filter on the crop). Writes
``output_dir/checkpoints/last.ckpt`` and resumes from it (or from ``ckpt_path=``, any
checkpoint); ``init_ckpt=`` starts from a checkpoint's weights (fine-tuning: a revlight
checkpoint or the authors' release). Validates on ``task.val_split`` where it has ground
truth (``best.ckpt`` follows the ``callbacks`` config's monitor).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from revlight.data.io import DataError
from revlight.data.module import StereoDataModule
from revlight.tasks.common import container, output_dir
from revlight.tasks.trainers import (build_trainer, finish_training, load_initial_weights,
                                     resume_checkpoint)
from revlight.tasks.claim import TRAIN_RUN_KEYS, TRAINER_KEYS, Made, made_of

log = logging.getLogger("revlight")


def share_beyond(folder: Path, max_disp: float, files: int = 16) -> tuple[float, int]:
    """The share (%) of the valid proxy pixels at or beyond ``max_disp`` in up to ``files``
    of ``folder``'s maps, spread over it, and how many maps were read."""
    from revlight.data import io

    paths = sorted(folder.glob("*.png"))
    chosen = paths[::max(1, len(paths) // files)][:files]
    valid = beyond = 0
    for path in chosen:
        values = io.read_disparity(path)
        valid += int((values > 0).sum())
        beyond += int((values >= max_disp).sum())
    return (100.0 * beyond / valid if valid else 0.0), len(chosen)


def warn_beyond_max_disp(folder: Path, max_disp: float | None, masked: bool) -> None:
    """Warn where proxies reach the network's ``max_disp``, which its output cannot."""
    if not max_disp:
        return
    share, read = share_beyond(folder, float(max_disp))
    if share > 0:
        log.warning("%s of the proxy pixels (in %d maps of %s) are at or beyond the "
                    "network's max_disp=%g, which it cannot predict: %s",
                    f"{share:.2f}%" if share >= 0.01 else "under 0.01%", read, folder,
                    max_disp, "left out (loss.max_disp_mask=true)" if masked else
                    "they are trained on (the authors' loss); loss.max_disp_mask=true leaves "
                    "them out")


@made_of(Made(keys=("data", "backbone", "loss", "proxy", "task", "seed", "optimizer",
                   "scheduler", *TRAINER_KEYS),
              files=("proxies", "task.proxies_right", "init_ckpt"), ignore=TRAIN_RUN_KEYS,
              fresh="task.resume=false"))
def train_stereo(cfg: Any) -> dict[str, Any]:
    """The task: fit ``backbone`` on ``data`` with ``loss`` and the proxies."""
    import lightning as L

    from revlight.backbones.module import StereoModule

    out = output_dir(cfg)
    if cfg.get("backbone") is None:
        import revlight

        raise ValueError("task=train_stereo needs a backbone (backbone=NAME, one of "
                         f"{', '.join(sorted(revlight.available('backbone')))})")
    t = cfg.task
    proxies = cfg.get("proxies")
    for folder in (proxies, t.proxies_right):
        if folder is not None and not Path(folder).is_dir():
            raise DataError(Path(folder), "proxy folder not found")
    loss = container(cfg.get("loss")) or {"name": "proxy"}
    source = None if proxies is not None or loss["name"] == "photo" else container(cfg.proxy)
    L.seed_everything(int(cfg.seed), workers=True, verbose=False)
    module = StereoModule(backbone=container(cfg.backbone), loss=loss, proxy=source,
                          lr=float(t.lr), lr_milestones=tuple(int(m) for m in t.lr_milestones),
                          lr_factor=float(t.lr_factor), optimizer=container(cfg.get("optimizer")),
                          scheduler=container(cfg.get("scheduler")))
    load_initial_weights(module.backbone, cfg.get("init_ckpt"), "backbone", cfg.backbone.name,
                         "backbone.")
    if proxies is not None:
        warn_beyond_max_disp(Path(proxies), getattr(module.backbone, "max_disp", None),
                             bool(loss.get("max_disp_mask")))
    val_split = t.val_split if t.val_split is not None else cfg.data.get("val_split")
    data_cfg = cfg.data.copy()
    OmegaConf.set_struct(data_cfg, False)
    data_cfg.val_split = val_split
    # flip-and-swap needs right-view labels; image reconstruction needs none
    flip = "stereo" if t.proxies_right is not None or loss["name"] == "photo" else "none"
    data = StereoDataModule(data_cfg, flip=flip if float(t.flip_p) > 0 else "none",
                            proxies=proxies, proxies_right=t.proxies_right,
                            flip_p=float(t.flip_p), batch_size=t.batch_size, crop=t.crop,
                            num_workers=t.num_workers,
                            colour_rule=str(t.get("colour_rule") or "authors_stereo"))
    trainer = build_trainer(cfg, out, checkpoint_every=int(t.checkpoint_every),
                            validates=val_split is not None,
                            limit_val_batches=t.val_frames if val_split is not None else 0)
    trainer.fit(module, datamodule=data,
                ckpt_path=resume_checkpoint(out, bool(t.resume), cfg.get("ckpt_path"), module))
    supervision = (f"proxies {proxies}" if proxies else f"proxy={source['name']}" if source
                   else f"loss={loss['name']}")
    return finish_training(trainer, out, f"{cfg.backbone.name} trained on {len(data.train_set)} "
                                         f"frames ({supervision})")
