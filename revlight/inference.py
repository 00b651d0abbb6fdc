"""``revlight.predict``: a stereo network's disparity map for a pair, in one call.

    import revlight
    disparity = revlight.predict("left.png", "right.png", model="psmnet_kitti")  # H x W

The network is loaded as ``ckpt=`` loads it (:func:`revlight.backbones.loading.load_network`)
and kept for the next call with the same arguments; the pair is padded on the top and right to
the network's multiple and the prediction cropped back (:func:`predict_pair`), as
``task=predict`` does.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from revlight.matching.base import as_image, check_pair

__all__ = ["predict"]


def _device(device: str | torch.device | None) -> torch.device:
    if device is None:
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(device)


@functools.lru_cache(maxsize=2)
def _cached_network(model: str, stamp: tuple[int, int], backbone: str | None,
                    max_disp: int | None, device: str) -> nn.Module:
    from revlight.backbones.loading import load_network

    del stamp  # part of the key only: a file rewritten since is loaded again
    arguments = {} if max_disp is None else {"max_disp": int(max_disp)}
    return load_network(model, backbone, **arguments).to(device).eval()


def _stamp(model: str) -> tuple[int, int]:
    path = Path(model)
    if path.is_file():
        stat = path.stat()
        return stat.st_mtime_ns, stat.st_size
    return 0, 0


def network(model: str | os.PathLike | nn.Module, backbone: str | None = None,
            max_disp: int | None = None, device: str | torch.device | None = None) -> nn.Module:
    """The network :func:`predict` runs: ``model`` itself when it is one, else the one its
    name or path loads (kept for the next call with the same arguments), in eval mode on
    ``device``."""
    target = _device(device)
    if isinstance(model, nn.Module):
        if backbone is not None or max_disp is not None:
            raise ValueError("backbone= and max_disp= choose what a file or name loads; a "
                             "network passed as model= is used as it is")
        return model.to(target).eval()
    return _cached_network(str(model), _stamp(str(model)), backbone, max_disp, str(target))


def predict(left: Any, right: Any, model: str | os.PathLike | nn.Module,
            backbone: str | None = None, max_disp: int | None = None,
            device: str | torch.device | None = None) -> np.ndarray:
    """The disparity of the left view of a rectified pair, in pixels.

    Args:
        left, right: the pair: paths, numpy arrays (H x W x 3 RGB or H x W grey, uint8,
            uint16 or float in [0, 1]), or tensors (B x 3 x H x W float in [0, 1]); any size.
        model: a released checkpoint's name (docs/models.md: ``psmnet_kitti`` or
            ``reversing_psmnet_kitti``, from ``$REVLIGHT_CHECKPOINTS`` or
            ``~/.cache/revlight/checkpoints``; nothing is downloaded), a checkpoint file (a
            revlight one, the authors' format or a state_dict), a pipeline run's folder, or a
            network (``nn.Module``).
        backbone: the network's name where the file does not say it (the authors' files).
        max_disp: the network's disparity range, where it differs from the file's or entry's.
        device: where the network runs; by default CUDA where available, else the CPU.

    Returns:
        float32 H x W (a batch: B x H x W), 0 where the network predicts nothing.

    Raises:
        revlight.data.io.DataError: a missing or unreadable file, or one that does not say
            its network without ``backbone``.
        ValueError / TypeError: images of different sizes or of a kind :func:`as_image`
            does not take.
    """
    net = network(model, backbone, max_disp, device)
    target = next(net.parameters()).device
    left_t, right_t = as_image(left, "left"), as_image(right, "right")
    check_pair(left_t, right_t)
    if left_t.shape[1] == 1:  # grey: the networks take three channels
        left_t, right_t = left_t.expand(-1, 3, -1, -1), right_t.expand(-1, 3, -1, -1)
    from revlight.backbones.module import predict_pair

    with torch.inference_mode():
        disparity = predict_pair(net, left_t.to(target).float(), right_t.to(target).float())
    maps = disparity[:, 0].float().cpu().numpy()
    return maps[0] if maps.shape[0] == 1 else maps
