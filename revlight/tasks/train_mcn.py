"""``task=train_mcn``: train the completion network on the sparse proxies of a dataset.

Reads ``data`` (the training split: MCN labels the very images it is trained on),
``proxies=DIR`` (the sparse D', e.g. ``task=proxies``' output), ``task.proxies_right=DIR``
(the right view's, ``task=proxies task.right=true``), ``completion`` and the ``task``
settings; writes ``output_dir/checkpoints/last.ckpt`` (every ``checkpoint_every`` steps and at
the end) and resumes from it. When the split has ground truth, the first ``val_frames``
frames measure the MCN's single-inference accuracy at each validation.

Training views (``task.views``), each drawn with probability ``flip_p`` (0.25):

- ``authors`` (the default, the authors' code): the right image, unmirrored, is the reference
  with the right-view proxies (its other view zeroed); the other samples are the pair as it
  is, the right head learning from the right-view proxies. Needs ``task.proxies_right``.
- ``mirror`` (the paper's text): the pair mirrored without swapping the views.
- ``none``: the pairs as they are.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from torch.utils.data import DataLoader, Subset

from revlight.data.io import DataError
from revlight.data.module import StereoDataModule, dataset_from_config
from revlight.tasks.common import container, output_dir, require_proxies
from revlight.tasks.trainers import (build_trainer, finish_training, load_initial_weights,
                                     resume_checkpoint)
from revlight.tasks.claim import TRAIN_RUN_KEYS, TRAINER_KEYS, Made, made_of

log = logging.getLogger("revlight")


def _check_crop(crop: Any, multiple: int) -> None:
    if crop and any(int(c) % multiple for c in crop):
        raise ValueError(f"the MCN training crop {list(crop)} must be multiples of {multiple}; "
                         f"set task.crop=[h,w]")


#: ``task.views`` and the flip rule of :mod:`revlight.data.augment` each one uses.
VIEWS = {"authors": "right_view", "mirror": "mono", "none": "none"}


@made_of(Made(keys=("data", "completion", "task", "seed", "optimizer", "scheduler",
                   *TRAINER_KEYS),
              files=("proxies", "task.proxies_right", "init_ckpt"), ignore=TRAIN_RUN_KEYS,
              fresh="task.resume=false"))
def train_mcn(cfg: Any) -> dict[str, Any]:
    """The task: fit the ``completion`` network on ``proxies`` over ``data``."""
    import lightning as L

    from revlight.completion.module import MCNModule

    out = output_dir(cfg)
    proxies = require_proxies(cfg, "train_mcn")
    if cfg.get("completion") is None:
        raise ValueError("task=train_mcn needs a completion network (completion=monoresmatch)")
    t = cfg.task
    views = str(t.views)
    if views not in VIEWS:
        raise ValueError(f"task.views must be one of {', '.join(VIEWS)}, got {views!r}")
    proxies_right = t.get("proxies_right")
    if proxies_right is not None:
        if not Path(proxies_right).is_dir():
            raise DataError(Path(proxies_right), "right-view proxy folder not found (run "
                                                 "task=proxies task.right=true first)")
        proxies_right = str(proxies_right)
    elif views == "authors":
        raise DataError(Path(str(proxies)), "task.views=authors trains on right-view samples "
                        "and needs their proxies: set task.proxies_right=DIR (task=proxies "
                        "task.right=true writes proxies_right/), or task.views=mirror")
    if t.get("lr_milestones") is not None:  # the stereo training's key, in epochs
        raise ValueError("the MCN's rate steps at task.lr_shares (shares of the run's steps); "
                         "task.lr_milestones (epochs) is the stereo training's")
    size = t.get("size")
    size = None if size is None else tuple(int(v) for v in size)
    L.seed_everything(int(cfg.seed), workers=True, verbose=False)
    module = MCNModule(
        completion=container(cfg.completion),
        p=float(t.p), random_sampling=bool(t.random_sampling), lr=float(t.lr),
        lr_shares=tuple(float(m) for m in t.lr_shares), lr_factor=float(t.lr_factor),
        photo_weight=float(t.photo_weight), smooth_weight=float(t.smooth_weight),
        berhu_max=str(t.berhu_max), smoothness=str(t.smoothness),
        right_proxy=bool(t.right_proxy), val_p=float(t.val_p), size=size,
        optimizer=container(cfg.get("optimizer")), scheduler=container(cfg.get("scheduler")),
        channels_last=bool(t.channels_last),
    )
    load_initial_weights(module.net, cfg.get("init_ckpt"), "completion network",
                         cfg.completion.name, "net.")
    crop = t.crop if t.crop is not None else (cfg.data.get("loader") or {}).get("crop")
    _check_crop(crop, module.hparams.multiple)
    if size is not None and crop and any(int(c) > int(s) for c, s in zip(crop, size)):
        raise ValueError(f"the MCN training crop {list(crop)} is larger than the frames resized "
                         f"to task.size={list(size)}")
    data = StereoDataModule(cfg.data, flip=VIEWS[views], proxies=str(proxies),
                            proxies_right=proxies_right, flip_p=float(t.flip_p),
                            batch_size=t.batch_size, crop=crop, num_workers=t.num_workers,
                            resize=size)
    data.setup("fit")
    val = []
    if int(t.val_frames) > 0:
        base = dataset_from_config(cfg.data, proxies=str(proxies))
        if len(base) and "gt" in base[0]:
            val = DataLoader(Subset(base, range(min(int(t.val_frames), len(base)))), batch_size=1)
    trainer = build_trainer(cfg, out, checkpoint_every=int(t.checkpoint_every),
                            validates=bool(val), limit_val_batches=1.0 if val else 0)
    trainer.fit(module, train_dataloaders=data.train_dataloader(), val_dataloaders=val,
                ckpt_path=resume_checkpoint(out, bool(t.resume), cfg.get("ckpt_path"), module))
    return finish_training(trainer, out, f"MCN trained on {len(data.train_set)} frames")
