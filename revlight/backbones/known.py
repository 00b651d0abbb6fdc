"""Known released checkpoints: ``ckpt=NAME`` finds a downloaded file by name and verifies it.

Released weights cannot be fetched at run time (revlight never downloads): download the file
from its ``url`` once and save it as ``<checkpoint dir>/<NAME><suffix>``, the checkpoint dir
being ``$REVLIGHT_CHECKPOINTS`` or ``~/.cache/revlight/checkpoints``. Then ``ckpt=NAME``
resolves to that file, checks its sha256 against the recorded one and builds the network the
entry names (``backbone``, ``arguments``) unless a ``backbone=`` is given. A ``sha256`` of None
means the digest has not been recorded yet: the file is used, and a warning prints the digest
it has, to compare with a colleague's copy and to record here.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
import os
from pathlib import Path
from typing import Any

from revlight.data.io import DataError

log = logging.getLogger("revlight")


@dataclasses.dataclass(frozen=True)
class KnownCheckpoint:
    """One released checkpoint.

    Attributes:
        backbone: the registered backbone it fits.
        arguments: the backbone's constructor arguments it was trained with.
        url: where to download it.
        source: who released it, and with which paper.
        suffix: the file's extension as saved (``.tar`` for the authors' releases).
        sha256: its digest, or None where not recorded yet.
    """

    backbone: str
    arguments: dict[str, Any]
    url: str
    source: str
    suffix: str = ".tar"
    sha256: str | None = None


_REVERSING = "Aleotti et al., ECCV 2020 (FilippoAleotti/Reversing): trained on MCN-BM/W-ARC proxies of KITTI raw"

#: name -> the checkpoint. The authors' MCN is a TensorFlow checkpoint, which revlight's
#: PyTorch monoResMatch does not read; it is not listed.
KNOWN: dict[str, KnownCheckpoint] = {
    "reversing_psmnet_kitti": KnownCheckpoint(
        "psmnet", {"max_disp": 192},
        "https://drive.google.com/file/d/1J1_VMQd2KmSJINwt6Ejuhi6Q6F8usOYm/view", _REVERSING),
    "reversing_iresnet_kitti": KnownCheckpoint(
        "iresnet", {"max_disp": 192},
        "https://drive.google.com/file/d/1HjkUiHRV9MPcZDVWdWxRHpaIHcPkSRbA/view", _REVERSING),
    "reversing_stereodepth_kitti": KnownCheckpoint(
        "stereodepth", {"max_disp": 192},
        "https://drive.google.com/file/d/1TsHrHFLXK-lDmINdZXOiOM0TCiNEAA4E/view", _REVERSING),
    "reversing_gwcnet_kitti": KnownCheckpoint(
        "gwcnet", {"max_disp": 192},
        "https://drive.google.com/file/d/1E83Cu1eF_tTShbjlG-b8_K3tgasU_tVy/view", _REVERSING),
}

#: RAFT-Stereo's released files (princeton-vl/RAFT-Stereo, README "Demos"): one zip holds all
#: five, each a plain state dict of ``nn.DataParallel`` (``module.<name>`` keys), saved under
#: the name it has in the zip; the arguments are the ones its demo command gives.
_RAFT_ZIP = ("https://www.dropbox.com/s/ftveifyqcomiwaq/models.zip (unzip; or the Google Drive "
             "folder https://drive.google.com/drive/folders/1booUFYEXmsdombVuglatP0nZXb5qI89J)")
_RAFT = "Lipson, Teed, Deng, 3DV 2021 (princeton-vl/RAFT-Stereo)"
KNOWN.update({
    "raftstereo-sceneflow": KnownCheckpoint(
        "raftstereo", {"iters": 32}, _RAFT_ZIP, f"{_RAFT}: trained on SceneFlow", ".pth"),
    "raftstereo-middlebury": KnownCheckpoint(
        "raftstereo", {"iters": 32}, _RAFT_ZIP,
        f"{_RAFT}: the SceneFlow model fine-tuned on Middlebury 2014 (their pick for images "
        "in the wild)", ".pth"),
    "raftstereo-eth3d": KnownCheckpoint(
        "raftstereo", {"iters": 32}, _RAFT_ZIP, f"{_RAFT}: the model of their ETH3D demo", ".pth"),
    "raftstereo-realtime": KnownCheckpoint(
        "raftstereo", {"iters": 7, "shared_backbone": True, "n_downsample": 3,
                       "n_gru_layers": 2, "slow_fast_gru": True}, _RAFT_ZIP,
        f"{_RAFT}: the realtime model (shared backbone, 1/8, two GRU levels, 7 updates)", ".pth"),
    "iraftstereo_rvc": KnownCheckpoint(
        "raftstereo", {"iters": 32, "context_norm": "instance"}, _RAFT_ZIP,
        f"{_RAFT}: iRaftStereo_RVC (Jiang et al., Robust Vision Challenge 2022, mixed "
        "datasets)", ".pth"),
})


#: Short names: ``psmnet_kitti`` for ``reversing_psmnet_kitti``, ``raftstereo_sceneflow`` for
#: ``raftstereo-sceneflow`` and so on.
ALIASES: dict[str, str] = {short: name for name in KNOWN
                           if (short := name.removeprefix("reversing_").replace("-", "_")) != name}


def canonical(name: str, known: dict[str, KnownCheckpoint] | None = None) -> str | None:
    """The known checkpoint ``name`` or its short name stands for, or None."""
    table = known or KNOWN
    if name in table:
        return name
    full = ALIASES.get(name)
    return full if full in table else None


def checkpoint_dir() -> Path:
    """Where downloaded checkpoints are looked for: ``$REVLIGHT_CHECKPOINTS`` or
    ``~/.cache/revlight/checkpoints``."""
    return Path(os.environ.get("REVLIGHT_CHECKPOINTS") or
                Path.home() / ".cache" / "revlight" / "checkpoints").expanduser()


def sha256_of(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def resolve(name: str, known: dict[str, KnownCheckpoint] | None = None
            ) -> tuple[Path, KnownCheckpoint]:
    """The verified file of the known checkpoint ``name`` (or its short name), and its entry.

    The file is ``<checkpoint dir>/<name><suffix>``, under the full name or the short one.

    Raises:
        DataError: the file has not been downloaded (saying from where and to where), or its
            sha256 is not the recorded one.
    """
    table = known or KNOWN
    full = canonical(name, table)
    if full is None:
        raise KeyError(f"no known checkpoint '{name}': the known ones are "
                       f"{', '.join(sorted(table))} (or without 'reversing_')")
    entry, folder = table[full], checkpoint_dir()
    names = [full] + [short for short, long in ALIASES.items() if long == full]
    path = next((folder / f"{n}{entry.suffix}" for n in names
                 if (folder / f"{n}{entry.suffix}").is_file()), folder / f"{full}{entry.suffix}")
    name = full
    if not path.is_file():
        raise DataError(path, f"the known checkpoint '{name}' ({entry.backbone}) is not "
                              f"downloaded: get it from {entry.url} and save it as this file "
                              "(revlight does not download; $REVLIGHT_CHECKPOINTS moves the folder)")
    digest = sha256_of(path)
    if entry.sha256 is None:
        log.warning("%s: no sha256 recorded for '%s' yet; this file's is %s", path, name, digest)
    elif digest != entry.sha256:
        raise DataError(path, f"sha256 {digest} is not the recorded {entry.sha256} of '{name}': "
                              "a different or damaged download; download it again")
    return path, entry


def describe() -> str:
    """The known checkpoints as a markdown table (name, network, arguments, file, url)."""
    rows = ["| name | short name | backbone | arguments | saved as | url |",
            "|:--|:--|:--|:--|:--|:--|"]
    short = {long: alias for alias, long in ALIASES.items()}
    for name, entry in KNOWN.items():
        args = ", ".join(f"{k}={v}" for k, v in entry.arguments.items())
        rows.append(f"| {name} | {short.get(name, '')} | {entry.backbone} | {args} | "
                    f"{name}{entry.suffix} | {entry.url} |")
    return "\n".join(rows)
