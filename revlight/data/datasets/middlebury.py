"""Middlebury v3 (MiddEval3): one folder per scene, PFM ground truth."""

from __future__ import annotations

from pathlib import Path

from revlight.data.datasets.base import Frame, StereoDataset, existing


class Middlebury(StereoDataset):
    """Middlebury v3: ``<root>/<split>/<Scene>/im0.png``, ``im1.png``, ``disp0GT.pfm``,
    ``mask0nocc.png`` (255 = non-occluded) and ``calib.txt``; ``root`` is the MiddEval3
    folder and ``split`` one of ``trainingQ``, ``trainingH``, ``trainingF`` (or ``test*``).
    The sample id is the scene's name.
    """

    name = "middlebury"

    default_split = "trainingQ"
    splits = ("trainingQ", "trainingH", "trainingF", "testQ", "testH", "testF")
    layout = "<data.root>/<split>/<Scene>/im0.png and im1.png (data.root is the MiddEval3 folder)"

    #: Scenes that count half in the per-image means (Middlebury v3's official weights of
    #: its training set, which the authors' test/middlebury.py applies).
    HALF_WEIGHT = frozenset({"PianoL", "Playroom", "Playtable", "Shelves", "Vintage"})

    def weight(self, scene: str) -> float:
        return 0.5 if scene in self.HALF_WEIGHT else 1.0

    def gt_folder(self, scene: Path) -> Path:
        return scene

    def list_frames(self) -> list[Frame]:
        base = self.root / self.split
        if not base.is_dir():
            return []
        frames = []
        for scene in sorted(p for p in base.iterdir() if (p / "im0.png").is_file()):
            gt = self.gt_folder(scene)
            frames.append(Frame(
                id=scene.name,
                left=scene / "im0.png",
                right=scene / "im1.png",
                gt=existing(gt / "disp0GT.pfm"),
                noc_mask=existing(gt / "mask0nocc.png"),
                calib=existing(scene / "calib.txt"),
                weight=self.weight(scene.name),
            ))
        return frames
