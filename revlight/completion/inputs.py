"""What a completion network is fed: random subsets of the sparse proxies, and the padding of
image and points to the network's multiple. Its training draws them so, and so does every
inference of the consensus (revlight.consensus), the next stage, which reads them from here.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

__all__ = ["pad_to_multiple", "sample_points"]


def sample_points(proxy: Tensor, p: float, generator: torch.Generator | None = None) -> Tensor:
    """Keep each valid proxy pixel independently with probability ``p``; the rest become 0.

    Args:
        proxy: B x 1 x H x W disparity, 0 = none.
        p: keep probability in [0, 1].
        generator: a generator on ``proxy``'s device (default: torch's global one).

    Returns:
        B x 1 x H x W: the kept points, 0 elsewhere.
    """
    if not 0.0 <= p <= 1.0:
        raise ValueError(f"sampling probability must be in [0, 1], got {p}")
    keep = torch.rand(proxy.shape, generator=generator, device=proxy.device) < p
    return torch.where(keep & (proxy > 0), proxy, torch.zeros_like(proxy))


def pad_to_multiple(image: Tensor, sparse: Tensor, multiple: int) -> tuple[Tensor, Tensor, tuple[int, int]]:
    """Pad on the bottom and right to a multiple of ``multiple``: the image by edge
    replication, the sparse points with zeros (no point). Returns both and the original size."""
    h, w = image.shape[-2:]
    ph, pw = (-h) % multiple, (-w) % multiple
    if ph or pw:
        image = F.pad(image, (0, pw, 0, ph), mode="replicate")
        sparse = F.pad(sparse, (0, pw, 0, ph))
    return image, sparse, (h, w)
