"""ETH3D two-view: Middlebury's layout of one folder per scene, with its own ground-truth
folders and equal scene weights."""

from __future__ import annotations

from pathlib import Path

from revlight.data.datasets.middlebury import Middlebury


class ETH3D(Middlebury):
    """ETH3D two-view: ``<root>/two_view_training/<scene>/im0.png``, ``im1.png``,
    ``calib.txt``, ground truth ``disp0GT.pfm`` and ``mask0nocc.png`` either in the scene
    folder or in ``<root>/two_view_training_gt/<scene>/`` (as the archives unpack). Grey
    images are read as three equal channels.
    """

    name = "eth3d"

    default_split = "two_view_training"
    splits = ("two_view_training", "two_view_test")
    layout = "<data.root>/<split>/<scene>/im0.png and im1.png"

    def weight(self, scene: str) -> float:
        return 1.0  # every scene alike (the authors' test/eth.py)

    def gt_folder(self, scene: Path) -> Path:
        separate = self.root / f"{self.split}_gt" / scene.name
        return separate if separate.is_dir() else scene
