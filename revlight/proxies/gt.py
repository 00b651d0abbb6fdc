"""Ground truth as proxies, for upper bounds."""

from __future__ import annotations

from typing import Any

from torch import Tensor


class GroundTruthProxy:
    """Ground truth as proxies, for upper bounds.

    Args:
        noc: use the non-occluded ground truth (``gt_noc``) instead of all of it.
    """

    def __init__(self, noc: bool = False) -> None:
        self.key = "gt_noc" if noc else "gt"

    def __call__(self, batch: dict[str, Any]) -> Tensor:
        if self.key not in batch:
            raise ValueError(f"proxy=gt needs '{self.key}', but the dataset "
                             f"'{batch['meta']['dataset'][0]}' has no such ground truth")
        return batch[self.key]
