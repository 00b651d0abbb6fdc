"""Training the monocular completion network (MCN) on sparse proxies: ``task=train_mcn``.

Each step draws the input points D'' from the proxies D' (each kept with probability ``p``;
without random sampling all of D' is the input) and supervises every output scale with all
of D', as the paper does. The losses follow the authors' code, all scales weight 1:

- proxy: berHu over the valid D' pixels, ``c = 0.2 max |error|`` over the whole batch, a
  pixel without a proxy counting with its prediction as error (``berhu_max="all"``, the
  code; ``"valid"``: over the proxy pixels only); for networks that predict the right view's
  disparity too (``forward_with_right``), berHu of the right head against the right-view
  proxies ``proxy_right`` when the batch has them (``right_proxy``, the code);
- image reconstruction (``photo_weight``): ``0.85 (1 - SSIM) / 2 + 0.15 L1`` of the left image
  from the right one warped by the left disparity and of the right image from the left one
  warped by the right head's;
- edge-aware smoothness (``smooth_weight``, 0.01) of the disparities in pixels as they are,
  ``|dx d w_x + dy d w_y|`` (``smoothness="raw"``, the code's), or of the mean-normalised
  disparities with the two terms apart (``"normalised"``, monodepth2's).

Samples whose reference is a right image (``meta["right_view"]``, the authors' right-view
samples; see :mod:`revlight.data.augment`) and mirrored pairs match their other view at
x + d: the warps turn the other way.

Adam (``lr`` 1e-4 as in the code) with the rate multiplied by ``lr_factor`` (0.5: halved) at
each of ``lr_shares``, shares of the run's total steps (the code halves at chosen steps;
shares carry over to any schedule length; the stereo training's ``lr_milestones`` are
epochs). Validation runs one inference per frame
(input points drawn with ``val_p``) and reports its accuracy against the ground truth.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import lightning as L
import torch
from torch import Tensor

from revlight.completion.inputs import (pad_to_multiple, resize_input, resize_output,
                                       sample_points)
from revlight.losses import (
    BERHU_MAX,
    berhu,
    edge_aware_smoothness,
    edge_aware_smoothness_raw,
    photometric,
)
from revlight.registry import build_from_config

#: Validation metrics logged (region / metric).
VAL_KEYS = ("d1", "epe", "bad1", "density")
#: Forms of the smoothness term: the authors' code's, or monodepth2's normalised one.
SMOOTHNESS = {"raw": edge_aware_smoothness_raw, "normalised": edge_aware_smoothness}


class MCNModule(L.LightningModule):
    """The completion network and its training.

    Args:
        completion: the completion config, ``{"name": ..., **arguments}`` (names and numbers
            only, so checkpoints reload).
        p: probability of each proxy point being an input point (the authors' code: 0.05;
            the paper's text: 1/1000).
        random_sampling: R; False feeds all of D' as input.
        lr, lr_shares, lr_factor: Adam's rate and its step schedule: multiplied by
            ``lr_factor`` at each of ``lr_shares`` of the run's steps.
        photo_weight, smooth_weight: weights of reconstruction and smoothness.
        berhu_c: berHu's ``c`` as a share of the batch's largest error.
        berhu_max: where that largest error is taken: ``"all"`` pixels (the code) or the
            ``"valid"`` proxy pixels.
        smoothness: ``"raw"`` (the code's) or ``"normalised"`` (see the module docstring).
        right_proxy: berHu of the right head against ``proxy_right`` (the code).
        val_p: input-point probability of the validation inference.
        multiple: validation frames are padded to a multiple of this.
        size: ``(height, width)`` validation frames are resized to instead, as training
            resizes them (``task.size``); None: padded.
        optimizer, scheduler: the ``optimizer`` and ``scheduler`` configs (None: Adam and
            ``multistep``, the authors'; see :mod:`revlight.optim`).
        channels_last: on the CPU, hold the network's weights channels-last
            (``torch.channels_last``), so that its convolutions run in that layout, the one
            oneDNN's convolutions of a few channels run fastest in (docs/benchmarks.md,
            "Rates"); the images stay channels-first for the losses. The same numbers up to
            the order of float sums. No effect on other devices.
    """

    def __init__(
        self,
        completion: dict[str, Any],
        p: float = 0.05,
        random_sampling: bool = True,
        lr: float = 1e-4,
        lr_shares: tuple[float, ...] = (0.6, 0.8),
        lr_factor: float = 0.5,
        photo_weight: float = 1.0,
        smooth_weight: float = 0.01,
        berhu_c: float = 0.2,
        berhu_max: str = "all",
        smoothness: str = "raw",
        right_proxy: bool = True,
        val_p: float = 0.05,
        multiple: int = 64,
        size: tuple[int, int] | None = None,
        optimizer: dict[str, Any] | None = None,
        scheduler: dict[str, Any] | None = None,
        channels_last: bool = True,
    ) -> None:
        super().__init__()
        if not 0.0 < p <= 1.0:
            raise ValueError(f"p must be in (0, 1], got {p}")
        if berhu_max not in BERHU_MAX:
            raise ValueError(f"berhu_max must be one of {', '.join(BERHU_MAX)}, got {berhu_max!r}")
        if size is not None and any(int(v) <= 0 or int(v) % multiple for v in size):
            raise ValueError(f"size must be positive multiples of {multiple}, got {list(size)}")
        if smoothness not in SMOOTHNESS:
            raise ValueError(f"smoothness must be one of {', '.join(SMOOTHNESS)}, got "
                             f"{smoothness!r}")
        self.save_hyperparameters()
        self.net = build_from_config("completion", dict(completion))
        from revlight.metrics import RegionMetrics

        self.val_metrics = RegionMetrics(protocol="proxy")  # scored as Table 1 scores its maps

    def forward(self, image: Tensor, sparse: Tensor) -> list[Tensor]:
        return self.net(image, sparse)

    def layout(self) -> None:
        """Put the network's weights in the training layout: channels-last where asked for
        (``channels_last``) and on the CPU."""
        weight = next(self.net.parameters(), None)
        if (self.hparams.get("channels_last", False) and weight is not None
                and weight.device.type == "cpu"):
            self.net.to(memory_format=torch.channels_last)

    def on_fit_start(self) -> None:
        self.layout()

    def inputs(self, proxy: Tensor) -> Tensor:
        """The input points of one step: a random subset of ``proxy`` (R) or all of it."""
        return sample_points(proxy, self.hparams.p) if self.hparams.random_sampling else proxy

    def losses(self, batch: dict[str, Any]) -> dict[str, Tensor]:
        """The loss terms of one training batch (``loss`` is their weighted sum)."""
        hp = self.hparams
        left, right, proxy = batch["left"], batch["right"], batch["proxy"]
        sparse = self.inputs(proxy)
        proxy_right = batch.get("proxy_right") if hp.get("right_proxy", True) else None
        with_right = (hp.photo_weight > 0 or proxy_right is not None) and hasattr(
            self.net, "forward_with_right")
        if with_right:
            outputs, outputs_right = self.net.forward_with_right(left, sparse)
        else:
            outputs, outputs_right = self.net(left, sparse), []
        # left x matches right x - d; x + d in a mirrored pair or a right-view sample
        other_side = self._flag(batch, "mirrored", left) ^ self._flag(batch, "right_view", left)
        sign = torch.where(other_side, 1.0, -1.0).to(left)
        c_over = hp.get("berhu_max", "valid")
        proxy_loss = sum(berhu(o, proxy, c_ratio=hp.berhu_c, c_over=c_over) for o in outputs)
        if proxy_right is not None:
            proxy_loss = proxy_loss + sum(berhu(o, proxy_right, c_ratio=hp.berhu_c,
                                                c_over=c_over) for o in outputs_right)
        zero = proxy_loss * 0.0
        photo = smooth = zero
        if hp.photo_weight > 0:
            photo = sum(photometric(left, right, o, sign) for o in outputs)
            photo = photo + sum(photometric(right, left, o, -sign) for o in outputs_right)
        if hp.smooth_weight > 0:
            smoothness = SMOOTHNESS[hp.get("smoothness", "normalised")]
            smooth = sum(smoothness(o, left) for o in outputs)
            smooth = smooth + sum(smoothness(o, right) for o in outputs_right)
        loss = proxy_loss + hp.photo_weight * photo + hp.smooth_weight * smooth
        return {"loss": loss, "proxy": proxy_loss, "photo": photo, "smooth": smooth,
                "points": (sparse > 0).float().mean()}

    @staticmethod
    def _flag(batch: dict[str, Any], key: str, like: Tensor) -> Tensor:
        """A per-sample bool of ``batch["meta"][key]`` (False where absent)."""
        meta = batch.get("meta")
        value = meta.get(key) if isinstance(meta, dict) else None
        if value is None:
            return torch.zeros(like.shape[0], dtype=torch.bool, device=like.device)
        return torch.as_tensor(value, device=like.device).bool().view(-1)

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> Tensor:
        terms = self.losses(batch)
        b = batch["left"].shape[0]
        self.log("train/loss", terms["loss"], prog_bar=True, batch_size=b)
        for key in ("proxy", "photo", "smooth"):
            self.log(f"train/{key}", terms[key], batch_size=b)
        return terms["loss"]

    @torch.no_grad()
    def sample_sheet(self, batch: dict[str, Any]) -> Any:
        """The batch's first sample as a picture (``revlight.viz.training_sheet``): image,
        proxy, the eval-mode prediction from ``val_p`` of its points, error vs the proxy."""
        from revlight.viz import training_sheet

        left, proxy = batch["left"][:1], batch["proxy"][:1]
        was_training = self.net.training
        self.net.eval()
        try:
            pred = self.predict_once(left, proxy)
        finally:
            self.net.train(was_training)
        return training_sheet(left[0].permute(1, 2, 0).float().cpu().numpy(),
                              proxy[0, 0].float().cpu().numpy(), pred[0, 0].float().cpu().numpy())

    @torch.no_grad()
    def predict_once(self, image: Tensor, proxy: Tensor, p: float | None = None) -> Tensor:
        """One inference, padded to the network's multiple and cropped back: B x 1 x H x W.

        Input points are drawn with probability ``p`` (default ``val_p``) under R, else all
        of ``proxy``.
        """
        p = self.hparams.val_p if p is None else p
        size = self.hparams.get("size")
        frame = image.shape[-2:]
        if size is not None:
            image, proxy = resize_input(image, proxy, tuple(size))
        sparse = sample_points(proxy, p) if self.hparams.random_sampling else proxy
        padded, sparse, (h, w) = pad_to_multiple(image, sparse, self.hparams.multiple)
        pred = self.net(padded, sparse)[-1][..., :h, :w]
        return pred if size is None else resize_output(pred, tuple(frame))

    def validation_step(self, batch: dict[str, Any], batch_idx: int) -> None:
        if "gt" not in batch or "proxy" not in batch:
            return
        pred = self.predict_once(batch["left"], batch["proxy"])
        self.val_metrics.update(pred, batch["gt"], gt_noc=batch.get("gt_noc"))

    def on_validation_epoch_end(self) -> None:
        from revlight.metrics import log_validation

        log_validation(self, self.val_metrics, VAL_KEYS)

    def configure_optimizers(self) -> Any:
        from revlight.optim import configure, steps_at_shares

        hp = self.hparams
        total = max(int(self.trainer.estimated_stepping_batches), 1)
        milestones = steps_at_shares(hp.lr_shares, total)
        return configure(self.net.parameters(), hp.lr, hp.get("optimizer"), hp.get("scheduler"),
                         milestones=milestones, factor=hp.lr_factor, milestone_interval="step",
                         total_steps=total)


def load_completion(path: str | Path) -> torch.nn.Module:
    """The completion network of a ``task=train_mcn`` checkpoint, in eval mode on the CPU.

    Raises:
        DataError: a missing or unreadable file, or one that is not an MCN checkpoint.
    """
    from revlight.checkpoints import read_checkpoint
    from revlight.data.io import DataError

    path = Path(path)
    ckpt = read_checkpoint(path)
    hparams = ckpt.get("hyper_parameters") if isinstance(ckpt, dict) else None
    if not hparams or "completion" not in hparams:
        raise DataError(path, "not a train_mcn checkpoint (no completion network settings)")
    net = build_from_config("completion", dict(hparams["completion"]))
    state = {k[len("net."):]: v for k, v in ckpt["state_dict"].items() if k.startswith("net.")}
    missing, unexpected = net.load_state_dict(state, strict=False)
    if missing or unexpected:
        raise DataError(path, f"weights do not fit {hparams['completion'].get('name')}: missing "
                              f"{missing[:5]}, unexpected {unexpected[:5]}")
    net.hparams_from_checkpoint = dict(hparams)  # p, random_sampling of its training
    return net.eval()
