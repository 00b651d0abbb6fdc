"""KITTI stereo 2015 and 2012 layouts."""

from __future__ import annotations

from pathlib import Path

from revlight.data.datasets.base import Frame, StereoDataset, existing, sorted_stems


class KITTI2015(StereoDataset):
    """KITTI stereo 2015: ``<root>/<split>/image_2/000000_10.png``, ``image_3``,
    ``disp_occ_0``, ``disp_noc_0``, ``obj_map`` (ground truth of the training split), and
    ``calib_cam_to_cam/000000.txt`` when the calibration archive is unpacked there.

    Only the ``_10`` frames have ground truth; they are the samples. ``split`` is
    ``training`` or ``testing``.
    """

    name = "kitti2015"
    splits = ("training", "testing")
    layout = "<data.root>/<split>/image_2/<id>_10.png and image_3/ (data.root holds training/ and testing/)"
    left_dir, right_dir = "image_2", "image_3"
    gt_dir, noc_dir, obj_dir = "disp_occ_0", "disp_noc_0", "obj_map"

    def calib_file(self, base: Path, stem: str) -> Path | None:
        return existing(base / "calib_cam_to_cam" / f"{stem.split('_')[0]}.txt")

    def list_frames(self) -> list[Frame]:
        base = self.root / self.split
        frames = []
        for left in sorted_stems(base / self.left_dir):
            if not left.stem.endswith("_10"):
                continue
            name = left.name
            frames.append(Frame(
                id=left.stem,
                left=left,
                right=base / self.right_dir / name,  # a missing right image fails on load
                gt=existing(base / self.gt_dir / name),
                gt_noc=existing(base / self.noc_dir / name),
                obj=existing(base / self.obj_dir / name) if self.obj_dir else None,
                lidar=existing(base / "lidar_0" / name),
                calib=self.calib_file(base, left.stem),
            ))
        return frames


class KITTI2012(KITTI2015):
    """KITTI stereo 2012: ``<root>/<split>/colored_0/000000_10.png``, ``colored_1``,
    ``disp_occ``, ``disp_noc`` and ``calib/000000.txt`` (P2, P3)."""

    name = "kitti2012"
    layout = "<data.root>/<split>/colored_0/<id>_10.png and colored_1/ (data.root holds training/ and testing/)"
    left_dir, right_dir = "colored_0", "colored_1"
    gt_dir, noc_dir, obj_dir = "disp_occ", "disp_noc", None

    def calib_file(self, base: Path, stem: str) -> Path | None:
        return existing(base / "calib" / f"{stem.split('_')[0]}.txt")
