"""Any pair of left/right folders, with an optional ground-truth folder."""

from __future__ import annotations

from pathlib import Path

from revlight.data.datasets.base import Frame, StereoDataset, sorted_stems
from revlight.data.io import DataError


class Folder(StereoDataset):
    """Pairs matched by file stem: ``<root>/<split>/<left>/x.png`` with ``<right>/x.png``.

    Args:
        root: the folder (``split`` is a subfolder of it, or empty for the root itself).
        left, right: the image subfolders.
        gt: optional subfolder of ground-truth disparities (``x.png`` x256 or ``x.pfm``).
        gt_noc: optional subfolder of non-occluded ground truth.
        focal, baseline: calibration for depth metrics (0: unknown).
    """

    name = "folder"
    default_split = ""

    def __init__(
        self,
        root: str | Path,
        split: str | None = None,
        proxies: str | Path | None = None,
        proxies_right: str | Path | None = None,
        limit: int | None = None,
        left: str = "left",
        right: str = "right",
        gt: str | None = None,
        gt_noc: str | None = None,
        focal: float = 0.0,
        baseline: float = 0.0,
    ) -> None:
        self.dirs = {"left": left, "right": right, "gt": gt, "gt_noc": gt_noc}
        self.focal, self.baseline = focal, baseline
        super().__init__(root, split, proxies, proxies_right, limit)

    def _find(self, folder: Path, stem: str, suffixes: tuple[str, ...]) -> Path | None:
        for suffix in suffixes:
            if (folder / f"{stem}{suffix}").is_file():
                return folder / f"{stem}{suffix}"
        return None

    def list_frames(self) -> list[Frame]:
        base = self.root / self.split if self.split else self.root
        lefts = sorted_stems(base / self.dirs["left"])
        frames, missing = [], []
        for left in lefts:
            right = self._find(base / self.dirs["right"], left.stem, (left.suffix, ".png", ".jpg"))
            if right is None:
                missing.append(left.name)
                continue
            gts = {
                key: self._find(base / self.dirs[key], left.stem, (".png", ".pfm"))
                if self.dirs[key] else None
                for key in ("gt", "gt_noc")
            }
            frames.append(Frame(id=left.stem, left=left, right=right, gt=gts["gt"],
                                gt_noc=gts["gt_noc"], focal=self.focal, baseline=self.baseline))
        if missing:
            raise DataError(base / self.dirs["right"],
                            f"no right image for {len(missing)} left image(s): "
                            f"{', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}")
        if frames and self.dirs["gt"] and all(f.gt is None for f in frames):
            raise DataError(base / self.dirs["gt"], "no ground-truth file matches the images")
        return frames
