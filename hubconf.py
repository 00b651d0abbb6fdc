"""torch.hub entry points: the stereo networks released with "Reversing the cycle", and
RAFT-Stereo's released models.

    net = torch.hub.load("<this repository or its folder>", "psmnet_kitti", source="local")
    net = torch.hub.load(..., "psmnet_kitti", path="psmnet_kitti.tar")

Nothing is downloaded: the weights come from ``path`` or, without it, from the checkpoint
folder (``$REVLIGHT_CHECKPOINTS`` or ``~/.cache/revlight/checkpoints``, the file saved as
``reversing_<name>.tar`` or ``<name>.tar``, RAFT-Stereo's under their names in its zip;
docs/models.md says where to get each). Each entry
returns the network in eval mode on the CPU; ``pretrained=False`` gives it untrained.
"""

from __future__ import annotations

from typing import Any

dependencies = ["torch", "numpy", "cv2", "lightning", "omegaconf"]


def _released(name: str, pretrained: bool, path: str | None, **kwargs: Any) -> Any:
    import revlight
    from revlight.backbones import known

    entry = known.KNOWN[known.canonical(name)]
    arguments = {**entry.arguments, **kwargs}
    if not pretrained:
        return revlight.build("backbone", entry.backbone, **arguments).eval()
    if path is None:
        return revlight.load_backbone(name, **kwargs)
    return revlight.load_backbone(entry.backbone, path, **arguments)


def psmnet_kitti(pretrained: bool = True, path: str | None = None, **kwargs: Any) -> Any:
    """PSMNet (stacked hourglass, max_disp 192) trained on MCN-BM/W-ARC proxies of KITTI raw."""
    return _released("psmnet_kitti", pretrained, path, **kwargs)


def gwcnet_kitti(pretrained: bool = True, path: str | None = None, **kwargs: Any) -> Any:
    """GwcNet-gc (max_disp 192) trained on MCN-BM/W-ARC proxies of KITTI raw."""
    return _released("gwcnet_kitti", pretrained, path, **kwargs)


def iresnet_kitti(pretrained: bool = True, path: str | None = None, **kwargs: Any) -> Any:
    """iResNet (max_disp 192) trained on MCN-BM/W-ARC proxies of KITTI raw."""
    return _released("iresnet_kitti", pretrained, path, **kwargs)


def stereodepth_kitti(pretrained: bool = True, path: str | None = None, **kwargs: Any) -> Any:
    """Stereodepth (ResNet-18 on both views, max_disp 192) trained on MCN-BM/W-ARC proxies of
    KITTI raw."""
    return _released("stereodepth_kitti", pretrained, path, **kwargs)


def _raftstereo(name: str, what: str):
    def entry(pretrained: bool = True, path: str | None = None, **kwargs: Any) -> Any:
        return _released(name, pretrained, path, **kwargs)

    entry.__name__ = name.replace("-", "_")
    entry.__doc__ = f"RAFT-Stereo ({what}), the official release's {name}.pth."
    return entry


raftstereo_sceneflow = _raftstereo("raftstereo-sceneflow", "trained on SceneFlow")
raftstereo_middlebury = _raftstereo("raftstereo-middlebury", "fine-tuned on Middlebury 2014")
raftstereo_eth3d = _raftstereo("raftstereo-eth3d", "their ETH3D demo's model")
raftstereo_realtime = _raftstereo("raftstereo-realtime", "the realtime model, 7 updates")
iraftstereo_rvc = _raftstereo("iraftstereo_rvc", "iRaftStereo_RVC, instance-norm context")
