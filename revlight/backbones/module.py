"""Training a stereo backbone on proxies (or by image reconstruction): ``task=train_stereo``.

The target of a batch is its ``proxy`` (read from ``proxies=DIR``) when it has one, else what
the ``proxy`` source computes from the batch (``gt``, ``lidar``, or a matcher and filter on
the crop). The loss is the ``loss`` component's: ``proxy`` (the weighted multi-scale smooth
L1 on valid pixels, the backbone's ``loss_weights`` unless the loss sets its own) or
``photo``. A batch without any valid proxy pixel gives a zero loss and zero gradients.

Adam (``lr`` 1e-4, betas 0.9 / 0.999) with the rate multiplied by ``lr_factor`` at each epoch
of ``lr_milestones`` (the authors' code: PSMNet 11 epochs, halved after epoch 8). Validation,
where the validation split has ground truth, pads each frame to the backbone's multiple and
reports the KITTI metrics of the finest output.
"""

from __future__ import annotations

from typing import Any

import lightning as L
import torch
import torch.nn.functional as F
from torch import Tensor

from revlight.registry import build_from_config

#: Validation metrics logged (region / metric).
VAL_KEYS = ("d1", "epe", "bad1", "bad3")


def pad_pair(left: Tensor, right: Tensor, multiple: int) -> tuple[Tensor, Tensor, tuple[int, int]]:
    """Pad a pair on the top and right (edge replication, as the authors' evaluation does)
    to multiples of ``multiple``; returns it and the original size."""
    h, w = left.shape[-2:]
    ph, pw = (-h) % multiple, (-w) % multiple
    if ph or pw:
        left = F.pad(left, (0, pw, ph, 0), mode="replicate")
        right = F.pad(right, (0, pw, ph, 0), mode="replicate")
    return left, right, (h, w)


def predict_pair(backbone: torch.nn.Module, left: Tensor, right: Tensor) -> Tensor:
    """The finest disparity of ``backbone`` (in eval mode) on a pair of any size:
    padded on the top and right, cropped back, negatives clipped. B x 1 x H x W."""
    padded_l, padded_r, (h, w) = pad_pair(left, right, int(getattr(backbone, "multiple", 64)))
    out = backbone(padded_l, padded_r)[-1]
    return out[..., out.shape[-2] - h:, :w].clamp_min(0)


class StereoModule(L.LightningModule):
    """A stereo backbone and its training.

    Args:
        backbone: the backbone config ``{"name": ..., **arguments}``.
        loss: the loss config (default ``{"name": "proxy"}``).
        proxy: the proxy source config, used for batches without a ``proxy`` (None: such a
            batch is an error, unless the loss needs no target).
        lr, lr_milestones, lr_factor: the rate and the ``multistep`` schedule: multiplied
            by ``lr_factor`` after each of ``lr_milestones``, epochs (the MCN's
            ``lr_shares`` are shares of its run).
        optimizer, scheduler: the ``optimizer`` and ``scheduler`` configs (None: Adam and
            ``multistep``, the authors'; see :mod:`revlight.optim`).
    """

    def __init__(
        self,
        backbone: dict[str, Any],
        loss: dict[str, Any] | None = None,
        proxy: dict[str, Any] | None = None,
        lr: float = 1e-4,
        lr_milestones: tuple[int, ...] = (8,),
        lr_factor: float = 0.5,
        optimizer: dict[str, Any] | None = None,
        scheduler: dict[str, Any] | None = None,
    ) -> None:
        super().__init__()
        self.save_hyperparameters()
        self.backbone = build_from_config("backbone", dict(backbone))
        self.loss_fn = build_from_config("loss", dict(loss or {"name": "proxy"}))
        if getattr(self.loss_fn, "weights", 0) is None:
            self.loss_fn.weights = list(getattr(self.backbone, "loss_weights", None) or []) or None
        if hasattr(self.loss_fn, "max_disp_mask"):
            self.loss_fn.max_disp = getattr(self.backbone, "max_disp", None)
        self.proxy_source = build_from_config("proxy", dict(proxy)) if proxy else None
        from revlight.metrics import RegionMetrics

        self.val_metrics = RegionMetrics()

    def forward(self, left: Tensor, right: Tensor) -> list[Tensor]:
        return self.backbone(left, right)

    def target(self, batch: dict[str, Any]) -> Tensor | None:
        """The batch's proxy: from files when present, else from the proxy source."""
        if "proxy" in batch:
            return batch["proxy"]
        if self.proxy_source is not None:
            with torch.no_grad():
                return self.proxy_source(batch)
        return None

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> Tensor:
        target = self.target(batch)
        if target is None and isinstance(self.loss_fn, _needs_target()):
            raise ValueError("no proxies for train_stereo: give proxies=DIR or a proxy source")
        outputs = self.backbone(batch["left"], batch["right"])
        loss = self.loss_fn(outputs, target, batch)
        b = batch["left"].shape[0]
        self.log("train/loss", loss, prog_bar=True, batch_size=b)
        if target is not None:
            self.log("train/proxy_density", (target > 0).float().mean(), batch_size=b)
        return loss

    @torch.no_grad()
    def sample_sheet(self, batch: dict[str, Any]) -> Any:
        """The batch's first sample as a picture (``revlight.viz.training_sheet``):
        image, proxy (none under ``loss=photo``), eval-mode prediction, error vs the proxy."""
        from revlight.viz import training_sheet

        left, right = batch["left"][:1], batch["right"][:1]
        target = self.target(batch)
        target = target[:1] if target is not None else torch.zeros_like(left[:, :1])
        was_training = self.backbone.training
        self.backbone.eval()
        try:
            pred = predict_pair(self.backbone, left, right)
        finally:
            self.backbone.train(was_training)
        return training_sheet(left[0].permute(1, 2, 0).float().cpu().numpy(),
                              target[0, 0].float().cpu().numpy(), pred[0, 0].float().cpu().numpy(),
                              getattr(self.backbone, "max_disp", None))

    def validation_step(self, batch: dict[str, Any], batch_idx: int) -> None:
        if "gt" not in batch:
            return
        pred = predict_pair(self.backbone, batch["left"], batch["right"])
        self.val_metrics.update(pred, batch["gt"], gt_noc=batch.get("gt_noc"), obj=batch.get("obj"))

    def on_validation_epoch_end(self) -> None:
        from revlight.metrics import log_validation

        log_validation(self, self.val_metrics, VAL_KEYS)

    def configure_optimizers(self) -> Any:
        from revlight.optim import configure

        hp = self.hparams
        return configure(self.backbone.parameters(), hp.lr, hp.get("optimizer"), hp.get("scheduler"),
                         milestones=[int(m) for m in hp.lr_milestones], factor=hp.lr_factor,
                         milestone_interval="epoch",
                         total_steps=lambda: self.trainer.estimated_stepping_batches)


def _needs_target() -> type:
    from revlight.losses import ProxyLoss

    return ProxyLoss
