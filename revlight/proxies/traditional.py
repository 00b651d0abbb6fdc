"""Traditional proxies: a matcher, then a confidence filter (BM/W, SGM/L, ...)."""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor

from revlight.matching.base import Matcher
from revlight.registry import build_from_config


def _component(kind: str, value: Any) -> Any:
    """A component given built, or as its config node ``{name: ..., ...}``."""
    if value is None or callable(value):
        return value
    return build_from_config(kind, value)


class TraditionalProxy:
    """Sparse proxies D' = F(S(left, right)): the matcher's disparities where the filter keeps
    them, optionally made dense by hole filling (the paper's "SGM/L hole-filling").

    Args:
        matcher: a built matcher, or its config (the ``matcher`` group, ``${matcher}``).
        filter: a built filter, or its config (``${filter}``); None keeps every valid pixel.
        holefill: fill the filtered-out pixels from their neighbours (dense output).
    """

    def __init__(self, matcher: Any = None, filter: Any = None, holefill: bool = False) -> None:
        if matcher is None:
            raise ValueError("traditional proxies need a matcher: choose one with matcher=NAME "
                             "(bm, sgm, opencv_sgbm, ...)")
        self.matcher: Matcher = _component("matcher", matcher)
        self.filter = _component("filter", filter)
        self.holefill = holefill
        check = getattr(self.filter, "check_matcher", None)
        if callable(check):  # a filter that needs something of its matcher says so now
            check(self.matcher)

    def __repr__(self) -> str:
        return (f"TraditionalProxy(matcher={self.matcher!r}, filter={self.filter!r}, "
                f"holefill={self.holefill})")

    @torch.no_grad()
    def __call__(self, batch: dict[str, Any]) -> Tensor:
        """Proxies of the left view, B x 1 x H x W (0 = filtered out or invalid)."""
        left, right = batch["left"], batch["right"]
        matching = self.matcher(left, right)
        disparity = matching.disparity
        mask = disparity > 0
        if self.filter is not None:
            mask = mask & self.filter(matching, left, right, self.matcher)
        if self.holefill:
            from revlight.filters.holefill import fill_holes

            return fill_holes(disparity, mask, matching.disparity_right)
        return torch.where(mask, disparity, torch.zeros_like(disparity))
