"""Load backbone weights: the authors' released checkpoints, revlight's, or a state_dict.

Three formats are recognised, by their keys:

- the authors' release (FilippoAleotti/Reversing): ``{"epoch", "state_dict", "optimizer"}``
  whose ``state_dict`` comes from an ``nn.DataParallel`` model: every key ``module.<name>``;
- a revlight Lightning checkpoint: ``{"state_dict": {"backbone.<name>": ...}, ...}``, the
  training module holding the network as ``self.backbone`` (other entries are ignored);
- a plain state_dict ``{<name>: tensor}`` (optionally with DataParallel's ``module.``).

Name conversion. revlight's backbones carry the original module names (PSMNet's
``feature_extraction.*``, ``dres*``, ``classif*``; GwcNet's likewise plus ``redir*``;
iResNet's ``stem_block``, ``disparity_estimation``, ``disparity_refinement``; Stereodepth's
``encoder.encoder.*`` and ``decoder.decoder.<i>``), so once the prefixes above are removed
the conversion is the identity for all four. One tolerance: BatchNorm's
``num_batches_tracked`` counters (absent from checkpoints of PyTorch < 0.4.1) are filled with
0 when missing.

Files are read with ``torch.load(path, map_location="cpu", weights_only=True)``: nothing in a
checkpoint is executed.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from revlight.checkpoints import read_checkpoint
from revlight.data.io import DataError

__all__ = ["backbone_from_checkpoint", "load_backbone", "load_network",
           "load_state_dict_checked", "read_checkpoint", "read_state_dict", "state_dict_of",
           "trained_network"]

_DATA_PARALLEL = "module."
_LIGHTNING = "backbone."
#: How many names an error lists before "... and N more".
_SHOWN = 8


def state_dict_of(checkpoint: Any, path: str | os.PathLike) -> dict[str, Tensor]:
    """The backbone's tensors in a checkpoint read from ``path`` (named in errors), prefixes
    (``module.``, ``backbone.``) removed.

    Raises:
        DataError: the checkpoint holds no tensors.
    """
    path = Path(path)
    if not isinstance(checkpoint, Mapping):
        raise DataError(path, f"holds a {type(checkpoint).__name__}, not a checkpoint dict")
    state = checkpoint.get("state_dict", checkpoint)
    if not isinstance(state, Mapping):
        raise DataError(path, f"its 'state_dict' is a {type(state).__name__}, not a dict")
    tensors = {k: v for k, v in state.items() if isinstance(k, str) and isinstance(v, Tensor)}
    if not tensors:
        raise DataError(path, "holds no tensors (expected a state_dict, the authors' "
                        "{'state_dict': {'module.<name>': tensor}} or a revlight checkpoint)")
    if any(k.startswith(_LIGHTNING) for k in tensors):
        # A revlight training checkpoint: the network's tensors only, not the module's others.
        tensors = {k[len(_LIGHTNING):]: v for k, v in tensors.items() if k.startswith(_LIGHTNING)}
    if all(k.startswith(_DATA_PARALLEL) for k in tensors):
        tensors = {k[len(_DATA_PARALLEL):]: v for k, v in tensors.items()}
    return tensors


def read_state_dict(path: str | os.PathLike) -> dict[str, Tensor]:
    """The backbone's tensors in a checkpoint file, prefixes (``module.``, ``backbone.``) removed.

    Raises:
        DataError: the file is missing, unreadable, or holds no tensors.
    """
    return state_dict_of(read_checkpoint(path), path)


def _listing(keys: list[str]) -> str:
    shown = ", ".join(keys[:_SHOWN])
    return shown + (f" ... and {len(keys) - _SHOWN} more" if len(keys) > _SHOWN else "")


def load_state_dict_checked(
    model: nn.Module, state: Mapping[str, Tensor], path: str | os.PathLike, name: str,
    kind: str = "backbone",
) -> None:
    """``model.load_state_dict(state)``, strict, with an error that names what does not fit.

    Raises:
        DataError: naming ``path``, the backbone, the missing and unexpected keys and the
            shape mismatches (checkpoint vs model).
    """
    expected = model.state_dict()
    state = dict(state)
    for key, value in expected.items():
        if key.endswith("num_batches_tracked") and key not in state:
            state[key] = torch.zeros_like(value)
    missing = [k for k in expected if k not in state]
    unexpected = [k for k in state if k not in expected]
    mismatched = [
        f"{k}: checkpoint {list(state[k].shape)} vs model {list(v.shape)}"
        for k, v in expected.items() if k in state and state[k].shape != v.shape
    ]
    problems = []
    if missing:
        problems.append(f"{len(missing)} missing key(s): {_listing(missing)}")
    if unexpected:
        problems.append(f"{len(unexpected)} unexpected key(s): {_listing(unexpected)}")
    if mismatched:
        problems.append(f"{len(mismatched)} shape mismatch(es): {_listing(mismatched)}")
    if problems:
        raise DataError(path, f"does not fit {kind} '{name}': " + "; ".join(problems))
    model.load_state_dict(state, strict=True)


def load_backbone(name: str, path: str | os.PathLike | None = None, **kwargs: object) -> nn.Module:
    """Build backbone ``name`` and load its weights from ``path``; returned in eval mode.

    Args:
        name: a registered backbone (``psmnet``, ``gwcnet``, ``iresnet``, ``stereodepth``,
            or a plugin's); without ``path``, a released checkpoint's name instead
            (``reversing_psmnet_kitti`` or ``psmnet_kitti``, docs/models.md), read from the
            checkpoint folder, or a revlight checkpoint file, which names its network.
        path: the authors' released checkpoint, a revlight checkpoint, or a state_dict file.
        **kwargs: the backbone's constructor arguments (e.g. ``max_disp=192``).

    Returns:
        The network in eval mode, on the CPU (move it with ``.to(device)``).

    Raises:
        DataError: the file cannot be read or its tensors do not fit the network.

    Example::

        net = revlight.load_backbone("psmnet", "psmnet_kitti.tar", max_disp=192)
        net = revlight.load_backbone("psmnet_kitti")   # saved in ~/.cache/revlight/checkpoints
        disparity = net(left, right)[0]          # B x 1 x H x W
    """
    if path is None:
        return load_network(name, **kwargs)
    return backbone_from_checkpoint(name, read_checkpoint(path), path, **kwargs)


def trained_network(folder: Path) -> Path:
    """The stereo network a pipeline run trained: ``<folder>/stages.json``'s ``train_stereo``
    stage's ``checkpoints/last.ckpt`` (``ckpt=outputs/experiments/psmnet_mcn_bmw``).

    Raises:
        DataError: the folder is no pipeline run's, or its run trained no stereo network.
    """
    stages = folder / "stages.json"
    if not stages.is_file():
        raise DataError(folder, "is a folder without stages.json: ckpt= takes a checkpoint "
                                "file or the folder of a pipeline run (an experiment's)")
    from revlight.data.io import read_json

    recorded = read_json(stages, "a pipeline run's stages.json")
    stage = recorded.get("train_stereo") if isinstance(recorded, dict) else None
    if stage is None:
        raise DataError(stages, "names no train_stereo stage: this run trained no stereo network")
    return Path(stage["folder"]) / "checkpoints" / "last.ckpt"


def load_network(model: str | os.PathLike, backbone: str | Mapping[str, Any] | None = None,
                 **arguments: Any) -> nn.Module:
    """The stereo network ``model`` names, in eval mode on the CPU: what ``ckpt=`` loads.

    Args:
        model: a released checkpoint's name (``revlight.backbones.known``: its downloaded,
            verified file and the network its entry names), a revlight checkpoint (which names
            its network), the authors' format or a state_dict (``backbone`` names the network),
            or a pipeline run's folder (the network it trained).
        backbone: the network's name or its config (``{"name": ..., "max_disp": ...}``) where
            the file does not say it; with a known checkpoint it must be the entry's.
        **arguments: constructor arguments that override the file's (``max_disp=...``).

    Raises:
        DataError: the file is missing or unreadable, does not say which network it holds and
            no ``backbone`` is given, holds another network than ``backbone``, or does not fit.
    """
    from revlight.backbones import known

    chosen = {"name": backbone} if isinstance(backbone, str) else (
        dict(backbone) if backbone is not None else None)
    path, entry = Path(model), None
    if not path.exists() and known.canonical(str(model)) is not None:
        path, entry = known.resolve(str(model))
    if path.is_dir():
        path = trained_network(path)
    checkpoint = read_checkpoint(path)
    hparams = checkpoint.get("hyper_parameters") if isinstance(checkpoint, dict) else None
    if entry is not None:
        params = {"name": entry.backbone, **entry.arguments}
        if chosen is not None:
            if chosen["name"] != entry.backbone:
                raise DataError(path, f"holds a {entry.backbone}, not the chosen "
                                      f"backbone={chosen['name']}: leave backbone= out")
            params = {**chosen, **entry.arguments}
    elif isinstance(hparams, dict) and isinstance(hparams.get("backbone"), dict):
        params = dict(hparams["backbone"])
    elif chosen is not None:
        params = chosen
    else:
        raise DataError(path, "does not say which network it holds: name it (backbone=NAME)")
    params.update(arguments)
    name = params.pop("name")
    return backbone_from_checkpoint(name, checkpoint, path, **params)


def backbone_from_checkpoint(name: str, checkpoint: Any, path: str | os.PathLike,
                             **kwargs: object) -> nn.Module:
    """:func:`load_backbone` from a checkpoint already read from ``path`` (named in errors)."""
    from revlight.registry import build

    model = build("backbone", name, **kwargs)
    load_state_dict_checked(model, state_dict_of(checkpoint, path), path, name)
    return model.eval()
