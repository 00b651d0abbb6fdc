"""StereoDataset: the common reader behind every dataset layout.

A subclass lists its frames (file paths per sample) for a split; loading, size checks,
calibration, proxies and the batch contract are shared here.
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from revlight.data import io
from revlight.data.batch import Sample
from revlight.data.io import DataError

log = logging.getLogger("revlight")


@dataclasses.dataclass
class Frame:
    """The files of one sample.

    Attributes:
        id: the sample id (left image stem for KITTI, scene name for Middlebury and ETH3D).
        left, right: image files.
        gt, gt_noc: disparity files (PNG16 or PFM) of all / non-occluded pixels.
        noc_mask: an 8-bit mask whose 255 marks non-occluded pixels (Middlebury, ETH3D),
            used with ``gt`` when there is no ``gt_noc`` file.
        obj: object map (> 0 = foreground).
        lidar: sparse LiDAR disparity PNG.
        velodyne: KITTI raw velodyne scan, projected when loaded (needs ``calib`` files).
        calib: calibration file(s) giving focal length and baseline.
        focal, baseline: known calibration (px, m), used when there is no calib file.
        weight: the frame's weight in a per-image mean (Middlebury's official weights: 0.5
            for five training scenes; 1 elsewhere), ``meta["weight"]``.
    """

    id: str
    left: Path
    right: Path
    gt: Path | None = None
    gt_noc: Path | None = None
    noc_mask: Path | None = None
    obj: Path | None = None
    lidar: Path | None = None
    velodyne: Path | None = None
    calib: Path | tuple[Path, ...] | None = None
    focal: float = 0.0
    baseline: float = 0.0
    weight: float = 1.0


def existing(path: Path) -> Path | None:
    """``path`` if the file exists, else None (optional files of a frame)."""
    return path if path.is_file() else None


def size_error(path: Path, shape: tuple[int, ...], against: str) -> DataError:
    """The error of a file whose H x W ``shape`` differs from ``against`` (what it must match)."""
    return DataError(path, f"size {shape[1]}x{shape[0]} differs from {against}")


def pair_size_error(frame: Frame, left: tuple[int, ...], right: tuple[int, ...]) -> DataError | None:
    """The error of a right image whose size differs from its left image's, or None."""
    if left[:2] == right[:2]:
        return None
    return size_error(frame.right, right, f"the left image {frame.left} ({left[1]}x{left[0]})")


def scale_problem(disparity: np.ndarray, path: Path, tiny: bool = True) -> str | None:
    """What a disparity map's values say against the KITTI x256 encoding, where it is sure:
    more than 1% of them saturated at 65535 (stored with a larger scale), or, with ``tiny``,
    every valid value under 1 px (stored unscaled: ground truth and LiDAR; a network's
    proxies may legitimately be that small, from a network that has not learnt); None
    otherwise. PFM maps are in pixels and not checked. ``task=check_data`` applies the fuller
    test."""
    if path.suffix.lower() != ".png":
        return None
    valid = disparity[disparity > 0]
    if valid.size == 0:
        return None
    if tiny and float(valid.max()) < 1.0:
        return (f"every value is under 1 px once divided by 256 (largest {float(valid.max()):.4f}):"
                " stored unscaled? expected round(disparity * 256)")
    saturated = float((valid >= 65535 / io.PNG16_SCALE - 1e-6).mean())
    if saturated > 0.01:
        return (f"{100 * saturated:.1f}% of the values are saturated at 65535: stored with a "
                "scale above 256? expected round(disparity * 256)")
    return None


def map_size_error(path: Path, shape: tuple[int, ...], size: tuple[int, int]) -> DataError | None:
    """The error of a map (ground truth, mask, proxy) not of its image's size, or None."""
    if tuple(shape[:2]) == tuple(size):
        return None
    return size_error(path, shape, f"its image ({size[1]}x{size[0]})")


def _tensor(array: np.ndarray) -> torch.Tensor:
    """H x W -> 1 x H x W, H x W x C -> C x H x W."""
    array = np.ascontiguousarray(array)
    return torch.from_numpy(array[None] if array.ndim == 2 else array.transpose(2, 0, 1).copy())


class StereoDataset(Dataset):
    """A split of a stereo dataset, as samples in the batch contract (revlight.data.batch).

    Args:
        root: the dataset's folder.
        split: which part (dataset-specific: ``training``/``testing`` for KITTI layouts);
            None reads the layout's ``default_split``.
        proxies: a folder of proxy disparities ``<id>.png`` (16-bit, x256) of the left view,
            e.g. the ``proxies/`` output of ``task=proxies``; each sample then has ``proxy``.
        proxies_right: the same for the right view (``proxy_right``).
        limit: keep only the first ``limit`` frames (0 or None: all).
    """

    #: Registered name, for messages and the ``meta.dataset`` field.
    name = "stereo"
    #: The split read when none is given.
    default_split = "training"
    #: The layout's splits, named in the error of a split that holds no frame (empty: any).
    splits: tuple[str, ...] = ()
    #: Where the layout expects its files, for the same error.
    layout = ""

    # The data's facts: what the rest of the method reads about this dataset. A ``data``
    # config sets them (``data.max_disp=...``; :func:`revlight.data.module.dataset_from_config`
    # gives them to the dataset it builds), and the component configs read them from there
    # (``${oc.select:data.max_disp,192}``). The defaults are conf/base/data.yaml's.
    #: The largest disparity of the data (px): matchers and networks default to it.
    max_disp: int = 192
    #: The baseline (m) the depth metrics assume; None: each frame's calibration.
    depth_baseline: float | None = None
    #: [height, width] the MCN trains and infers at, frames resized to it (None: padded).
    mcn_size: list[int] | None = None
    #: The method's constants at this data's resolution (``gamma``, ``wild_window``,
    #: ``apkr_window``; empty: the KITTI-sized defaults of each component).
    scale: dict | None = None

    #: The names of the facts above, in the order a ``data`` config lists them.
    FACTS = ("max_disp", "depth_baseline", "mcn_size", "scale")

    def __init__(
        self,
        root: str | Path,
        split: str | None = None,
        proxies: str | Path | None = None,
        proxies_right: str | Path | None = None,
        limit: int | None = None,
    ) -> None:
        self.root = Path(root).expanduser()
        self.split = self.default_split if split is None else split
        self.proxies = Path(proxies) if proxies else None
        self.proxies_right = Path(proxies_right) if proxies_right else None
        self.limit = int(limit) if limit else None  # a layout may list only these
        self._scale_checked: set[Path] = set()  # the maps (and proxy folders) checked
        self.prepare()
        if not self.root.is_dir():
            raise DataError(self.root, f"{self.name} dataset folder not found (set data.root)")
        frames = self.list_frames()
        if limit:
            frames = frames[:limit]
        if not frames:
            raise DataError(self.root, self.no_frames())
        self.frames: list[Frame] = frames
        # Every sample of a dataset has the same keys (the collate needs it): a frame that
        # lacks a file some other frame has gets an empty (all-invalid) map for it.
        self.fields = {
            key for key in ("gt", "gt_noc", "noc_mask", "obj", "lidar", "velodyne")
            if any(getattr(f, key) is not None for f in frames)
        }
        for folder in (self.proxies, self.proxies_right):
            if folder is not None and not folder.is_dir():
                raise DataError(folder, "proxy folder not found (run task=proxies or distill)")

    def __repr__(self) -> str:
        return f"{type(self).__name__}(root={str(self.root)!r}, split={self.split!r}, frames={len(self)})"

    # -- what a layout provides ------------------------------------------------------------
    def prepare(self) -> None:
        """Called before the frames are listed (the synthetic dataset generates itself here)."""

    def no_frames(self) -> str:
        """The one line of a split without frames: the valid splits, the expected layout, and
        a root that names a split folder itself (``data.root=.../kitti2015/training``)."""
        parts = [f"no {self.name} frames found for split '{self.split}'"]
        if self.splits and self.split not in self.splits:
            parts.append(f"data.split must be one of {', '.join(self.splits)}")
        if self.layout:
            parts.append(f"expected {self.layout}")
        if self.root.name in self.splits:
            parts.append(f"data.root names a split folder: set data.root={self.root.parent} "
                         f"data.split={self.root.name}")
        return "; ".join(parts)

    def list_frames(self) -> list[Frame]:
        """The frames of ``self.split`` under ``self.root``, in a fixed order."""
        raise NotImplementedError

    # -- loading ---------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.frames)

    @property
    def ids(self) -> list[str]:
        return [f.id for f in self.frames]

    def calibration(self, frame: Frame) -> tuple[float, float]:
        """(focal px, baseline m) of a frame; (0, 0) when unknown."""
        if frame.calib is None:
            return frame.focal, frame.baseline
        return io.read_focal_baseline(frame.calib)

    def read_pair(self, frame: Frame) -> tuple[np.ndarray, np.ndarray]:
        left, right = io.read_image(frame.left), io.read_image(frame.right)
        error = pair_size_error(frame, left.shape, right.shape)
        if error is not None:
            raise error
        return left, right

    def _map(self, path: Path, size: tuple[int, int], reader: Any = io.read_disparity,
             proxy: bool = False) -> np.ndarray:
        values = reader(path)
        error = map_size_error(path, values.shape, size)
        if error is not None:
            raise error
        if reader is io.read_disparity:
            problem = scale_problem(values, path, tiny=not proxy)
            if problem is not None:
                raise DataError(path, f"{problem}; task=check_data data={self.name} lists every "
                                      "such file")
        return values

    def check_scale(self, path: Path, values: np.ndarray, left: np.ndarray, right: np.ndarray,
                    kind: str) -> None:
        """Check a PNG map's stored scale against its frame's images, once per file
        (:func:`revlight.data.scale.stored_scale`). Ground truth and LiDAR are measurements:
        another scale stops the task. Proxies are a method's output, which may be wrong in
        any way: another scale is a warning, once per folder. Right-view maps are not
        checked (they match the other way)."""
        if path.suffix.lower() != ".png" or path in self._scale_checked:
            return
        if kind == "proxies" and path.parent in self._scale_checked:
            return
        self._scale_checked.add(path)
        if path.parent == self.proxies_right:
            return
        from revlight.data.scale import scale_message, stored_scale

        found = stored_scale(left, right, values)
        if found is None:
            return
        if kind == "proxies":
            self._scale_checked.add(path.parent)
            log.warning("%s: %s (proxies; the other files of %s are not checked again)", path,
                        scale_message(found, output=True), path.parent)
            return
        raise DataError(path, f"{kind}: {scale_message(found)}; task=check_data "
                              f"data={self.name} lists every such file")

    def __getitem__(self, index: int) -> Sample:
        frame = self.frames[index]
        left, right = self.read_pair(frame)
        size = left.shape[:2]
        focal, baseline = self.calibration(frame)
        sample: dict[str, Any] = {"left": _tensor(left), "right": _tensor(right)}
        empty = np.zeros(size, np.float32)
        fields = self.fields
        if "gt" in fields:
            gt = self._map(frame.gt, size) if frame.gt is not None else empty
            if frame.gt is not None:
                self.check_scale(frame.gt, gt, left, right, "ground truth")
            sample["gt"] = _tensor(gt)
            if frame.gt_noc is not None:
                sample["gt_noc"] = _tensor(self._map(frame.gt_noc, size))
            elif frame.noc_mask is not None:
                mask = self._map(frame.noc_mask, size, _read_mask)
                sample["gt_noc"] = _tensor(np.where(mask == 255, gt, 0).astype(np.float32))
            elif fields & {"gt_noc", "noc_mask"}:
                sample["gt_noc"] = _tensor(empty)
        if "obj" in fields:
            obj = self._map(frame.obj, size, _read_mask) if frame.obj is not None else empty
            sample["obj"] = _tensor(obj > 0)
        if frame.lidar is not None:
            lidar = self._map(frame.lidar, size)
            self.check_scale(frame.lidar, lidar, left, right, "LiDAR")
            sample["lidar"] = _tensor(lidar)
        elif frame.velodyne is not None:
            sample["lidar"] = _tensor(self.project_velodyne(frame, size))
        elif fields & {"lidar", "velodyne"}:
            sample["lidar"] = _tensor(empty)
        for key, folder in (("proxy", self.proxies), ("proxy_right", self.proxies_right)):
            if folder is not None:
                path = folder / f"{frame.id}.png"
                if not path.is_file():
                    raise DataError(path, f"no proxy for frame '{frame.id}' in {folder}")
                proxy = self._map(path, size, proxy=True)
                self.check_scale(path, proxy, left, right, "proxies")
                sample[key] = _tensor(proxy)
        sample["meta"] = {
            "id": frame.id, "dataset": self.name, "split": self.split,
            "focal": float(focal), "baseline": float(baseline),
            "height": int(size[0]), "width": int(size[1]), "weight": float(frame.weight),
        }
        return sample  # type: ignore[return-value]

    def check_proxies(self) -> None:
        """Before a training starts: every frame has its proxy files, and they are not all
        empty (an all-zero folder would train a network on nothing at a loss of exactly 0).

        Reads files only until one holds a valid pixel (one file, usually), and checks that
        one's scale (:func:`scale_problem`: saturation is an error; all values under 1 px a
        warning, since a network's output may be that small).

        Raises:
            DataError: naming the folder and the frames without a file, or the folder whose
                files are all empty.
        """
        for folder in (self.proxies, self.proxies_right):
            if folder is None:
                continue
            missing = [f.id for f in self.frames if not (folder / f"{f.id}.png").is_file()]
            if missing:
                shown = ", ".join(missing[:5]) + (f" ... and {len(missing) - 5} more"
                                                  if len(missing) > 5 else "")
                raise DataError(folder, f"{len(missing)} of {len(self.frames)} frames have no "
                                        f"proxy file here: {shown} (rerun the task that wrote "
                                        "it, or limit the frames with data.limit)")
            for frame in self.frames:  # up to the first file with a value: its scale too
                path = folder / f"{frame.id}.png"
                values = io.read_disparity(path)
                if (values > 0).any():
                    problem = scale_problem(values, path, tiny=False)
                    if problem is not None:
                        raise DataError(path, f"{problem}; task=check_data data={self.name} "
                                              "lists every such file")
                    if float(values.max()) < 1.0:
                        log.warning("%s: every value is under 1 px once divided by 256 (largest "
                                    "%.4f): proxies stored unscaled, or from a network that has "
                                    "not learnt", path, float(values.max()))
                    break
            else:
                raise DataError(folder, f"all {len(self.frames)} proxy files are empty (no valid "
                                        "pixel): nothing to train on; check the task that wrote "
                                        "them (its filter may reject everything)")

    def project_velodyne(self, frame: Frame, size: tuple[int, int]) -> np.ndarray:
        """Sparse LiDAR disparity from a velodyne scan (KITTI raw overrides this)."""
        raise DataError(frame.velodyne, f"{self.name} cannot project velodyne scans")


def _read_mask(path: Path) -> np.ndarray:
    """An 8-bit mask or object map as H x W uint8."""
    image = io.read_raw_image(path, "an 8-bit mask")
    if image.ndim == 3:
        image = image[:, :, 0]
    if image.dtype != np.uint8:
        raise DataError(path, f"a mask must be 8-bit, found {image.dtype}")
    return image


def sorted_stems(folder: Path, suffixes: tuple[str, ...] = (".png", ".jpg", ".jpeg")) -> list[Path]:
    """The image files of a folder, sorted by name."""
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in suffixes and p.is_file())
