"""Reading and writing stereo data, with errors that name the file and the problem.

Conventions (docs/data.md): images are returned as float32 H x W x 3 RGB in [0, 1];
disparities as float32 H x W in pixels, 0 = invalid. Every write is atomic: the bytes go to
a temporary file in the destination folder, which is then renamed over the target, so an
interrupted run never leaves a half-written file under the final name.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import cv2
import numpy as np

#: KITTI 16-bit PNG disparity: value = round(disparity * 256), 0 = invalid.
PNG16_SCALE = 256.0


class DataError(ValueError):
    """Bad input data: the message names the file and what is wrong with it."""

    def __init__(self, path: str | os.PathLike, problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{path}: {problem}")


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file + rename); creates the folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def _require_file(path: Path, what: str) -> None:
    if not path.is_file():
        problem = "is a folder, not a file" if path.is_dir() else "no such file"
        raise DataError(path, f"{problem} (expected {what})")


def _imread(path: str | os.PathLike, what: str, flags: int = cv2.IMREAD_UNCHANGED) -> np.ndarray:
    path = Path(path)
    _require_file(path, what)
    raw = np.fromfile(path, dtype=np.uint8)
    image = cv2.imdecode(raw, flags) if raw.size else None
    if image is None:
        raise DataError(path, f"unreadable or corrupt image ({raw.size} bytes; expected {what})")
    return image


def read_image(path: str | os.PathLike) -> np.ndarray:
    """An 8- or 16-bit grey or colour image as float32 H x W x 3 RGB in [0, 1].

    Grey images (ETH3D) are repeated on the three channels; an alpha channel is dropped.
    """
    image = _imread(path, "an image")
    scale = 65535.0 if image.dtype == np.uint16 else 255.0
    if image.dtype not in (np.uint8, np.uint16):
        raise DataError(path, f"unsupported image type {image.dtype} (expected 8 or 16 bit)")
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    elif image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2RGB)
    else:
        image = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
    return image.astype(np.float32) / scale


def write_image(path: str | os.PathLike, image: np.ndarray) -> Path:
    """Write an RGB image (float in [0, 1], or uint8) as PNG, atomically."""
    array = np.asarray(image)
    if array.dtype != np.uint8:
        array = (np.clip(array, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    if array.ndim == 3:
        array = cv2.cvtColor(array, cv2.COLOR_RGB2BGR)
    ok, encoded = cv2.imencode(".png", array)
    if not ok:
        raise DataError(path, "could not encode the image as PNG")
    return atomic_write_bytes(path, encoded.tobytes())


def read_png16(path: str | os.PathLike, scale: float = PNG16_SCALE, what: str = "disparity") -> np.ndarray:
    """A KITTI-style 16-bit PNG (value = round(x * scale), 0 = invalid) as float32 H x W.

    Raises:
        DataError: missing or corrupt file, or a PNG that is not single-channel 16-bit.
    """
    image = _imread(path, f"a 16-bit PNG of {what} x {scale:g}")
    if image.dtype != np.uint16 or image.ndim != 2:
        channels = 1 if image.ndim == 2 else image.shape[2]
        raise DataError(
            path,
            f"not a 16-bit single-channel {what} PNG (found {image.dtype}, {channels} "
            f"channel(s)); {what} maps are stored as uint16 = round({what} * {scale:g})",
        )
    return image.astype(np.float32) / scale


def write_png16(path: str | os.PathLike, values: np.ndarray, scale: float = PNG16_SCALE) -> Path:
    """Write float H x W as a 16-bit PNG of round(x * scale), atomically.

    Invalid values (<= 0, NaN, inf) become 0; values beyond 65535 / scale are clipped.
    """
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 2:
        raise DataError(path, f"a 16-bit PNG holds one H x W map, got shape {array.shape}")
    valid = np.isfinite(array) & (array > 0)
    encoded = np.where(valid, np.clip(np.round(array * scale), 1, 65535), 0).astype(np.uint16)
    ok, data = cv2.imencode(".png", encoded)
    if not ok:
        raise DataError(path, "could not encode the map as a 16-bit PNG")
    return atomic_write_bytes(path, data.tobytes())


def read_disparity(path: str | os.PathLike) -> np.ndarray:
    """A disparity map: KITTI 16-bit PNG (x256) or PFM (inf = invalid) -> float32 H x W, 0 = invalid."""
    path = Path(path)
    if path.suffix.lower() == ".pfm":
        disparity = read_pfm(path)
        if disparity.ndim != 2:
            raise DataError(path, f"a disparity PFM is grey (Pf), found {disparity.shape[2]} channels")
        return np.where(np.isfinite(disparity) & (disparity > 0), disparity, 0).astype(np.float32)
    return read_png16(path)


def write_disparity(path: str | os.PathLike, disparity: np.ndarray) -> Path:
    """Write a disparity map (pixels, 0 = invalid) as a KITTI 16-bit PNG, atomically."""
    return write_png16(path, disparity)
