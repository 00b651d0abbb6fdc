"""DrivingStereo: per-sequence folders of left, right and disparity images."""

from __future__ import annotations

from pathlib import Path

from revlight.data.datasets.base import Frame, StereoDataset, existing, sorted_stems


class DrivingStereo(StereoDataset):
    """DrivingStereo: ``<root>/<split>-left-image/<sequence>/<stem>.jpg``,
    ``<split>-right-image/...``, ``<split>-disparity-map/<sequence>/<stem>.png`` (16-bit,
    x256); ``split`` is ``train`` or ``test``. Sequence folders are optional (files may lie
    directly in the split folders). The sample id is the image stem.
    """

    name = "drivingstereo"

    default_split = "test"
    splits = ("train", "test")
    layout = "<data.root>/<split>-left-image/<sequence>/<stem>.jpg and <split>-right-image/"

    def list_frames(self) -> list[Frame]:
        lefts_root = self.root / f"{self.split}-left-image"
        if not lefts_root.is_dir():
            return []
        folders = [lefts_root] + sorted(p for p in lefts_root.iterdir() if p.is_dir())
        frames = []
        for folder in folders:
            relative = folder.relative_to(lefts_root)
            for left in sorted_stems(folder):
                right = self.root / f"{self.split}-right-image" / relative / left.name
                gt = self.root / f"{self.split}-disparity-map" / relative / f"{left.stem}.png"
                frames.append(Frame(id=left.stem, left=left, right=right, gt=existing(gt)))
        return frames
