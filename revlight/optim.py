"""Optimisers and learning-rate schedules: the ``optimizer`` and ``scheduler`` config groups.

Both training modules (the MCN's and the stereo networks') build their optimiser and schedule
here from two small configs, so every training offers the same choices:

- ``optimizer``: ``{"name": "adam" | "adamw" | "sgd", **arguments}`` (the rate is the task's
  ``lr``; Adam and AdamW run fused, one kernel for all parameters, unless ``fused`` or
  ``foreach`` is given), or ``{"_target_": "torch.optim.RAdam", **arguments}`` for any other
  ``torch.optim.Optimizer`` class; None is Adam with betas (0.9, 0.999), the authors'.
- ``scheduler``: ``{"name": "multistep" | "cosine" | "onecycle" | "none", **arguments}``;
  None is ``multistep``, the authors' step schedule, whose factor is the task's
  ``lr_factor`` and whose milestones are, for the stereo networks, the task's
  ``lr_milestones`` (epochs), and for the MCN the steps at the task's ``lr_shares``
  (shares of the run's steps: :func:`steps_at_shares`). ``cosine`` and ``onecycle`` span
  the run's total optimiser steps and are stepped every step.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Any

import torch

OPTIMIZERS = ("adam", "adamw", "sgd")
SCHEDULERS = ("multistep", "cosine", "onecycle", "none")


def build_optimizer(params: Iterable[torch.nn.Parameter], cfg: dict[str, Any] | None,
                    lr: float) -> torch.optim.Optimizer:
    """The optimiser of ``params`` at rate ``lr`` from an ``optimizer`` config.

    Raises:
        ValueError: an unknown name, naming the known ones, or a ``_target_`` that is not an
            optimiser class.
        TypeError: an argument the optimiser does not take.
    """
    cfg = dict(cfg or {"name": "adam"})
    target = cfg.pop("_target_", None)
    name = cfg.pop("name", None)
    if target is not None:
        from hydra.utils import get_class

        cls = get_class(target)
        if not (isinstance(cls, type) and issubclass(cls, torch.optim.Optimizer)):
            raise ValueError(f"optimizer._target_={target} is not a torch.optim.Optimizer class")
        return cls(params, lr=lr, **cfg)
    if name == "adam":
        cfg.setdefault("betas", (0.9, 0.999))
        params = list(params)
        return torch.optim.Adam(params, lr=lr, **_fused(params, _tuples(cfg)))
    if name == "adamw":
        params = list(params)
        return torch.optim.AdamW(params, lr=lr, **_fused(params, _tuples(cfg)))
    if name == "sgd":
        return torch.optim.SGD(params, lr=lr, **cfg)
    raise ValueError(f"unknown optimizer '{name}'; known: {', '.join(OPTIMIZERS)}, or "
                     "optimizer._target_=<a torch.optim class>")


def build_scheduler(optimizer: torch.optim.Optimizer, cfg: dict[str, Any] | None, *,
                    milestones: Sequence[int], factor: float, milestone_interval: str,
                    total_steps: int | Callable[[], int]) -> dict[str, Any] | None:
    """Lightning's ``lr_scheduler`` entry for a ``scheduler`` config, or None for ``none``.

    Args:
        optimizer: the optimiser to schedule.
        cfg: the ``scheduler`` config (None: ``multistep``).
        milestones: ``multistep``'s milestones, in ``milestone_interval`` units.
        factor: ``multistep``'s factor at each milestone.
        milestone_interval: ``"epoch"`` or ``"step"``: the unit of ``milestones``.
        total_steps: the run's optimiser steps (``cosine`` and ``onecycle`` span them), or a
            function giving them, called only by those two.

    Raises:
        ValueError: an unknown name, naming the known ones.
    """
    cfg = dict(cfg or {"name": "multistep"})
    name = cfg.pop("name", None)
    if name in ("cosine", "onecycle"):
        total = max(int(total_steps() if callable(total_steps) else total_steps), 1)
        total += int(cfg.get("extra_steps", 0) or 0) if name == "onecycle" else 0
    if name == "none":
        return None
    if name == "multistep":
        scheduler: Any = torch.optim.lr_scheduler.MultiStepLR(
            optimizer, sorted(int(m) for m in milestones), gamma=float(factor))
        return {"scheduler": scheduler, "interval": milestone_interval}
    if name == "cosine":
        scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(
            optimizer, T_max=total, eta_min=float(cfg.get("min_lr", 0.0)))
        return {"scheduler": scheduler, "interval": "step"}
    if name == "onecycle":
        rates = [group["lr"] for group in optimizer.param_groups]
        scheduler = torch.optim.lr_scheduler.OneCycleLR(
            optimizer, max_lr=rates, total_steps=total,
            pct_start=float(cfg.get("pct_start", 0.3)),
            div_factor=float(cfg.get("div_factor", 25.0)),
            final_div_factor=float(cfg.get("final_div_factor", 1e4)),
            anneal_strategy=str(cfg.get("anneal_strategy", "cos")),
            # momentum cycles only where the optimiser has one (Adam's beta1, SGD's momentum)
            cycle_momentum=bool(cfg.get("cycle_momentum", True)) and (
                "betas" in optimizer.defaults or optimizer.defaults.get("momentum", 0) > 0))
        return {"scheduler": scheduler, "interval": "step"}
    raise ValueError(f"unknown scheduler '{name}'; known: {', '.join(SCHEDULERS)}")


def steps_at_shares(shares: Sequence[float], total_steps: int) -> list[int]:
    """The optimiser steps at ``shares`` of a run of ``total_steps`` (``multistep``'s
    milestones in steps): each rounded, at least 1, each once, in order."""
    return sorted({max(1, int(round(float(s) * total_steps))) for s in shares})


def configure(params: Iterable[torch.nn.Parameter], lr: float, optimizer: dict | None,
              scheduler: dict | None, **schedule: Any) -> Any:
    """What ``LightningModule.configure_optimizers`` returns for these configs."""
    opt = build_optimizer(params, optimizer, lr)
    entry = build_scheduler(opt, scheduler, **schedule)
    return opt if entry is None else {"optimizer": opt, "lr_scheduler": entry}


def _fused(params: list, cfg: dict[str, Any]) -> dict[str, Any]:
    """``cfg`` with ``fused=True`` where it names neither ``fused`` nor ``foreach`` and every
    parameter is a floating-point CPU or CUDA tensor: the update of all parameters in one
    kernel instead of a dozen tensor operations per parameter (the same arithmetic up to
    float rounding; on the CPU, torch's default is the loop over parameters)."""
    if "fused" in cfg or "foreach" in cfg:
        return cfg
    tensors = []
    for p in params:
        group = p.get("params") if isinstance(p, dict) else [p]
        if isinstance(group, torch.Tensor):
            group = [group]
        if not isinstance(group, (list, tuple)):
            return cfg  # a group's iterable is for the optimiser alone to read
        tensors += group
    if tensors and all(isinstance(t, torch.Tensor) and t.is_floating_point()
                       and t.device.type in ("cpu", "cuda") for t in tensors):
        return {**cfg, "fused": True}
    return cfg


def _tuples(cfg: dict[str, Any]) -> dict[str, Any]:
    """Config lists (``betas: [0.9, 0.999]``) as the tuples torch's Adam checks for."""
    return {k: tuple(v) if isinstance(v, list) else v for k, v in cfg.items()}
