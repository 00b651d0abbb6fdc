"""Reading and writing stereo data, with errors that name the file and the problem.

Conventions (docs/data.md): images are returned as float32 H x W x 3 RGB in [0, 1];
disparities as float32 H x W in pixels, 0 = invalid. Every write is atomic: the bytes go to
a temporary file in the destination folder, which is then renamed over the target, so an
interrupted run never leaves a half-written file under the final name.
"""

from __future__ import annotations

import logging
import math
import os
import re
import tempfile
from pathlib import Path
from typing import Any

import cv2
import numpy as np

log = logging.getLogger("revlight")

#: KITTI 16-bit PNG disparity: value = round(disparity * 256), 0 = invalid.
PNG16_SCALE = 256.0


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _umask()


class DataError(ValueError):
    """Bad input data: the message names the file and what is wrong with it."""

    def __init__(self, path: str | os.PathLike, problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{path}: {problem}")


def atomic_write_bytes(path: str | os.PathLike, data: bytes, fsync: bool = False) -> Path:
    """Write ``data`` to ``path`` atomically (a temporary file in the same folder, then a
    rename); creates the folder. A failed write (a full disk, an interrupt) removes the
    temporary file and leaves an earlier ``path`` as it was. ``fsync`` flushes the data to
    the disk before the rename (checkpoints), so a crash cannot leave a renamed, empty file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # the writer's pid in the name: a cleanup removes only temporaries whose writer is gone
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp",
                               dir=path.parent)
    try:
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes owner-only files; keep the usual mode
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            if fsync:
                handle.flush()
                os.fsync(handle.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        # a full disk, a read-only folder: the message names the file, which os's may not
        raise DataError(path, f"could not be written ({exc.strerror or exc}); what was there "
                              "before is kept") from exc
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def read_json(path: str | os.PathLike, what: str = "a JSON file") -> Any:
    """The value of a JSON file revlight wrote (atomically), or a clear error naming it.

    Raises:
        DataError: the file is missing, unreadable or not JSON (cut short by a disk full, or
            edited by hand).
    """
    import json

    path = Path(path)
    _require_file(path, what)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise DataError(path, f"cannot be read as {what} ({exc}): remove it or restore it "
                              "from a copy") from None


def _require_file(path: Path, what: str) -> None:
    if not path.is_file():
        problem = "is a folder, not a file" if path.is_dir() else "no such file"
        raise DataError(path, f"{problem} (expected {what})")


def read_raw_image(path: str | os.PathLike, what: str, flags: int = cv2.IMREAD_UNCHANGED) -> np.ndarray:
    """An image file decoded as stored (dtype and channels untouched, OpenCV's BGR order).

    Raises:
        DataError: missing or corrupt file; ``what`` says what was expected there.
    """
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
    image = read_raw_image(path, "an image")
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
    image = read_raw_image(path, f"a 16-bit PNG of {what} x {scale:g}")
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

    Invalid values (<= 0, NaN, inf) become 0; values beyond 65535 / scale are clipped to it,
    with a warning that counts them and names the file (a PFM keeps any value).
    """
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 2:
        raise DataError(path, f"a 16-bit PNG holds one H x W map, got shape {array.shape}")
    valid = np.isfinite(array) & (array > 0)
    clipped = int(np.count_nonzero(valid & (array * scale > 65535.5)))
    if clipped:
        log.warning("%s: %d value(s) above %.3f clipped to it (the most a 16-bit PNG x %g "
                    "holds; largest %.2f); write a .pfm to keep them", path, clipped,
                    65535 / scale, scale, float(array[valid].max()))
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
    """Write a disparity map (pixels, 0 = invalid) atomically: a KITTI 16-bit PNG, or for a
    ``.pfm`` path a grey PFM of float32 with inf where there is no value (Middlebury's
    convention; any value is kept)."""
    if Path(path).suffix.lower() == ".pfm":
        array = np.asarray(disparity, dtype=np.float64)
        if array.ndim != 2:
            raise DataError(path, f"a disparity PFM holds one H x W map, got shape {array.shape}")
        valid = np.isfinite(array) & (array > 0)
        return write_pfm(path, np.where(valid, array, np.inf).astype(np.float32))
    return write_png16(path, disparity)


# -- PFM ---------------------------------------------------------------------------------------

# Magic, width, height, scale: whitespace-separated tokens, so both the usual one-item-per-line
# header and writers that put everything on fewer lines are accepted.
_PFM_TOKEN = re.compile(rb"\s*(\S+)")
_PFM_CHANNELS = {b"PF": 3, b"Pf": 1}


def read_pfm(path: str | os.PathLike) -> np.ndarray:
    """Read a PFM file (Middlebury, ETH3D, SceneFlow ground truth).

    Rows are returned top to bottom (the file stores them bottom to top); inf and NaN are
    kept as they are (they mark missing ground truth). Both byte orders are read: the sign of
    the scale line gives it (negative = little endian). Bytes after the pixel data are ignored.

    Args:
        path: the ``.pfm`` file.

    Returns:
        float32 H x W for a grey file (``Pf``), float32 H x W x 3 for a colour one (``PF``).

    Raises:
        DataError: missing file, bad magic, malformed header, or truncated pixel data.
    """
    path = Path(path)
    _require_file(path, "a PFM file")
    data = path.read_bytes()
    tokens: list[bytes] = []
    end = 0
    for _ in range(4):
        match = _PFM_TOKEN.match(data, end)
        if match is None:
            break
        tokens.append(match.group(1))
        end = match.end()
        if tokens[0] not in _PFM_CHANNELS:  # say "not a PFM" before any other header complaint
            raise DataError(path, f"not a PFM file: magic {tokens[0][:8]!r}, expected b'PF' or b'Pf'")
    if len(tokens) < 4 or end >= len(data) or not data[end : end + 1].isspace():
        raise DataError(path, "bad PFM header: expected 'PF' or 'Pf', 'width height', scale, newline")
    channels = _PFM_CHANNELS[tokens[0]]
    try:
        width, height, scale = int(tokens[1]), int(tokens[2]), float(tokens[3])
    except ValueError:
        raise DataError(path, f"bad PFM header: size {tokens[1]!r} x {tokens[2]!r}, scale "
                              f"{tokens[3]!r} are not numbers") from None
    if width <= 0 or height <= 0 or scale == 0 or not math.isfinite(scale):
        raise DataError(path, f"bad PFM header: size {width} x {height}, scale {scale:g} "
                              "(size must be positive, scale non-zero)")
    offset = end + 1  # exactly one whitespace byte separates the header from the pixels
    expected = width * height * channels * 4
    found = len(data) - offset
    if found < expected:
        raise DataError(path, f"truncated: expected {expected} bytes of pixel data, found {found}")
    dtype = "<f4" if scale < 0 else ">f4"
    pixels = np.frombuffer(data, dtype=dtype, count=width * height * channels, offset=offset)
    shape = (height, width) if channels == 1 else (height, width, channels)
    # flipud gives a view; astype makes a native-endian, writable, top-to-bottom copy.
    return np.flipud(pixels.reshape(shape)).astype(np.float32)


def write_pfm(path: str | os.PathLike, array: np.ndarray, little_endian: bool = True) -> Path:
    """Write a float map as PFM, atomically.

    Args:
        path: destination file.
        array: H x W (written as grey ``Pf``) or H x W x 3 (colour ``PF``); H x W x 1 is grey.
            Stored as float32; inf and NaN are kept.
        little_endian: byte order of the pixel data (scale -1 if True, +1 otherwise).

    Returns:
        The path written.

    Raises:
        DataError: the array is not H x W, H x W x 1 or H x W x 3.
    """
    values = np.asarray(array)
    if values.ndim == 3 and values.shape[2] == 1:
        values = values[:, :, 0]
    if not (values.ndim == 2 or (values.ndim == 3 and values.shape[2] == 3)) or 0 in values.shape:
        raise DataError(path, f"a PFM holds a non-empty H x W or H x W x 3 map, got shape {values.shape}")
    magic = "Pf" if values.ndim == 2 else "PF"
    height, width = values.shape[:2]
    header = f"{magic}\n{width} {height}\n{-1.0 if little_endian else 1.0}\n".encode("ascii")
    pixels = np.ascontiguousarray(np.flipud(values), dtype="<f4" if little_endian else ">f4")
    return atomic_write_bytes(path, header + pixels.tobytes())


# -- calibration -------------------------------------------------------------------------------

def _read_text(path: str | os.PathLike, what: str) -> tuple[Path, str]:
    path = Path(path)
    _require_file(path, what)
    try:
        return path, path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise DataError(path, f"not a text file (expected {what}): {error}") from None


def _parse_numbers(text: str) -> np.ndarray | None:
    """The whitespace-separated numbers of ``text``, or None if one of them is not a number."""
    try:
        values = [float(token) for token in text.split()]
    except ValueError:
        return None
    return np.array(values, dtype=np.float64) if values else None


def _parse_kitti_calib(path: Path, text: str) -> dict[str, np.ndarray]:
    calib: dict[str, np.ndarray] = {}
    for line in text.splitlines():
        key, sep, rest = line.partition(":")
        values = _parse_numbers(rest) if sep else None
        # Non-numeric entries (calib_time: 09-Jan-2012 13:57:47) carry nothing we use.
        if values is not None and key.strip():
            calib[key.strip()] = values
    if not calib:
        raise DataError(path, "no 'key: number number ...' lines (expected a KITTI calibration file)")
    return calib


def read_kitti_calib(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a KITTI calibration text file of ``key: v1 v2 ...`` lines.

    Works for ``calib_cam_to_cam.txt`` (``P_rect_02``, ``R_rect_00``, ...),
    ``calib_velo_to_cam.txt`` (``R``, ``T``) and the per-frame files of KITTI 2012/2015,
    object and odometry (``P2``, ``R0_rect``, ``Tr_velo_to_cam``, ...). Lines whose values
    are not all numbers (``calib_time: 09-Jan-2012 13:57:47``) are skipped.

    Args:
        path: the calibration file.

    Returns:
        key -> flat float64 array of the line's values (reshape as needed: ``P_rect_02`` holds
        12 values of a 3 x 4 matrix, ``R`` 9 of a 3 x 3, ``T`` 3, in metres).

    Raises:
        DataError: missing file, or no numeric ``key: values`` line at all.
    """
    path, text = _read_text(path, "a KITTI calibration file")
    return _parse_kitti_calib(path, text)


def _matrix(calib: dict, keys: tuple[str, ...], shape: tuple[int, int]) -> np.ndarray | None:
    """The first of ``keys`` present in ``calib``, reshaped; None if none is present."""
    for key in keys:
        if key in calib:
            values = np.asarray(calib[key], dtype=np.float64)
            if values.size != shape[0] * shape[1]:
                raise ValueError(f"calibration entry {key!r} has {values.size} values, expected "
                                 f"{shape[0] * shape[1]} ({shape[0]} x {shape[1]})")
            return values.reshape(shape)
    return None


def kitti_focal_baseline(calib: dict) -> tuple[float, float]:
    """Focal length and stereo baseline of KITTI's colour pair (cameras 2 and 3).

    Each rectified projection is ``P = K [I | t]`` in the frame of rectified camera 0, so
    ``P[0, 3] = f * t_x`` and the camera centre lies at ``x = -t_x``. Camera 3 sits to the
    right of camera 2, hence baseline = ``(P_rect_02[0, 3] - P_rect_03[0, 3]) / f`` > 0.
    (The tiny ``c_x * t_z`` part of ``P[0, 3]`` is ignored, as everyone does: < 0.1 mm.)

    Args:
        calib: a dict from :func:`read_kitti_calib` with ``P_rect_02`` and ``P_rect_03``
            (raw, 2015 ``calib_cam_to_cam``) or ``P2`` and ``P3`` (object, odometry style).

    Returns:
        (focal length in pixels, baseline in metres), about (721.5, 0.54) for KITTI.

    Raises:
        ValueError: the projection matrices are missing or not 3 x 4.
    """
    p2 = _matrix(calib, ("P_rect_02", "P2"), (3, 4))
    p3 = _matrix(calib, ("P_rect_03", "P3"), (3, 4))
    missing = [name for name, p in (("P_rect_02 (or P2)", p2), ("P_rect_03 (or P3)", p3)) if p is None]
    if missing:
        raise ValueError(f"calibration lacks {' and '.join(missing)}; found keys: "
                         f"{', '.join(sorted(calib)) or 'none'}")
    focal = float(p2[0, 0])
    if not focal > 0:
        raise ValueError(f"calibration focal length P_rect_02[0, 0] = {focal:g} is not positive")
    return focal, float((p2[0, 3] - p3[0, 3]) / focal)


def write_simple_calib(path: str | os.PathLike, focal: float, baseline: float) -> Path:
    """Write revlight's simple calibration (synthetic dataset), atomically.

    The file holds two lines, ``focal: <pixels>`` and ``baseline: <metres>``, in the same
    ``key: value`` syntax as KITTI's files; :func:`read_focal_baseline` reads it back exactly.

    Args:
        path: destination file, usually ``calib/<id>.txt``.
        focal: focal length in pixels (> 0).
        baseline: baseline in metres (> 0).

    Raises:
        DataError: focal or baseline is not a positive finite number.
    """
    focal, baseline = float(focal), float(baseline)
    if not (math.isfinite(focal) and math.isfinite(baseline) and focal > 0 and baseline > 0):
        raise DataError(path, f"focal ({focal:g}) and baseline ({baseline:g}) must be positive")
    # repr is the shortest text that reads back as the same float.
    return atomic_write_text(path, f"focal: {focal!r}\nbaseline: {baseline!r}\n")


_MIDDLEBURY_CAM = re.compile(r"^\s*cam0\s*=", re.MULTILINE)


def read_middlebury_calib(path: str | os.PathLike) -> dict:
    """Read a Middlebury v3 (or ETH3D two-view) ``calib.txt`` of ``key=value`` lines.

    Example lines: ``cam0=[3997.684 0 1176.728; 0 3997.684 1011.728; 0 0 1]``,
    ``doffs=131.111``, ``baseline=193.001`` (mm), ``width=2964``, ``ndisp=280``.
    Depth in mm is ``baseline * focal / (disparity + doffs)``.

    Args:
        path: the ``calib.txt`` file.

    Returns:
        Every entry as in the file (``cam0``, ``cam1`` as 3 x 3 float64 arrays, numbers as
        floats, ``baseline`` still in mm; non-numeric values skipped), plus ``focal``
        (``cam0[0, 0]``, pixels) and ``baseline_m`` (metres).

    Raises:
        DataError: missing file, a matrix that is not 3 x 3, or no ``cam0`` or ``baseline``.
    """
    path, text = _read_text(path, "a Middlebury calib.txt")
    calib: dict = {}
    for line in text.splitlines():
        key, sep, value = line.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not key:
            continue
        if value.startswith("["):
            numbers = _parse_numbers(value.strip("[]").replace(";", " "))
            if numbers is None or numbers.size != 9:
                raise DataError(path, f"{key} is not a 3 x 3 matrix: {value!r}")
            calib[key] = numbers.reshape(3, 3)
        else:
            numbers = _parse_numbers(value)
            if numbers is not None and numbers.size == 1:
                calib[key] = float(numbers[0])
    missing = [key for key in ("cam0", "baseline") if key not in calib]
    if missing:
        raise DataError(path, f"not a Middlebury calib.txt: no {' or '.join(missing)} "
                              f"(found: {', '.join(calib) or 'nothing'})")
    calib["focal"] = float(calib["cam0"][0, 0])
    calib["baseline_m"] = calib["baseline"] / 1000.0
    return calib


def read_focal_baseline(path: str | os.PathLike) -> tuple[float, float]:
    """Focal length (pixels) and baseline (metres) from any calibration file revlight reads.

    The format is told by the content: a Middlebury/ETH3D ``calib.txt`` (a ``cam0=`` line),
    revlight's simple format (``focal:`` and ``baseline:`` lines, :func:`write_simple_calib`),
    or a KITTI file with the colour pair's projections (``P_rect_02``/``P_rect_03`` or
    ``P2``/``P3``).

    Args:
        path: the calibration file.

    Returns:
        (focal length in pixels, baseline in metres).

    Raises:
        DataError: missing file or none of the formats above.
    """
    path, text = _read_text(path, "a calibration file")
    if _MIDDLEBURY_CAM.search(text):
        calib = read_middlebury_calib(path)
        return calib["focal"], calib["baseline_m"]
    calib = _parse_kitti_calib(path, text)
    if "focal" in calib and "baseline" in calib:
        return float(calib["focal"][0]), float(calib["baseline"][0])
    try:
        return kitti_focal_baseline(calib)
    except ValueError as error:
        raise DataError(path, f"unknown calibration format (expected 'focal:'/'baseline:' lines, "
                              f"KITTI P_rect_02/P_rect_03 or a Middlebury cam0=): {error}") from None


# -- KITTI velodyne ----------------------------------------------------------------------------

def read_velodyne(path: str | os.PathLike) -> np.ndarray:
    """Read a KITTI velodyne scan (``velodyne_points/data/*.bin``).

    Args:
        path: the ``.bin`` file: little-endian float32 records of (x, y, z, reflectance).

    Returns:
        float32 N x 4: x forward, y left, z up (metres, velodyne frame), reflectance in [0, 1].

    Raises:
        DataError: missing file, or a size that is not a whole number of 16-byte points.
    """
    path = Path(path)
    _require_file(path, "a KITTI velodyne .bin scan")
    size = path.stat().st_size
    if size % 16:
        raise DataError(path, f"size {size} bytes is not a multiple of 16 (4 float32 per point); "
                              "not a KITTI velodyne scan or truncated")
    return np.fromfile(path, dtype="<f4").reshape(-1, 4).astype(np.float32)


def _homogeneous(matrix: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[: matrix.shape[0], : matrix.shape[1]] = matrix
    return out


def _velo_to_cam(calib: dict) -> np.ndarray:
    transform = _matrix(calib, ("Tr_velo_to_cam",), (3, 4))
    if transform is not None:
        return _homogeneous(transform)
    rotation, translation = _matrix(calib, ("R",), (3, 3)), _matrix(calib, ("T",), (3, 1))
    if rotation is None or translation is None:
        raise ValueError("velodyne calibration lacks R and T (calib_velo_to_cam.txt) or "
                         f"Tr_velo_to_cam; found keys: {', '.join(sorted(calib)) or 'none'}")
    return _homogeneous(np.hstack([rotation, translation]))


def project_velodyne(
    points: np.ndarray,
    calib_velo_to_cam: dict,
    calib_cam_to_cam: dict,
    height: int,
    width: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Project a velodyne scan into the left colour camera (KITTI camera 2).

    Points go velodyne -> camera 0 (``Tr_velo_to_cam`` = [R | T]) -> rectified camera 0
    (``R_rect_00``) -> image 2 (``P_rect_02``). Kept are the points ahead of the scanner
    (x_velo > 0) and of the camera (positive depth) that land inside the image; each goes to
    the pixel nearest its projection (pixel centres at integer coordinates, 0-based), and
    where several share a pixel the nearest one wins, since the farther ones are occluded.

    Args:
        points: N x 4 (or N x 3) float, from :func:`read_velodyne`.
        calib_velo_to_cam: :func:`read_kitti_calib` of ``calib_velo_to_cam.txt`` (``R``,
            ``T``), or any dict with ``Tr_velo_to_cam`` (3 x 4, object-style files).
        calib_cam_to_cam: :func:`read_kitti_calib` of ``calib_cam_to_cam.txt``
            (``R_rect_00``, ``P_rect_02``, ``P_rect_03``; ``R0_rect``, ``P2``, ``P3`` accepted).
        height: image height in pixels.
        width: image width in pixels.

    Returns:
        (depth, disparity): float32 H x W each, depth in metres along camera 2's optical
        axis, disparity = focal * baseline / depth in pixels; 0 where no point landed.

    Raises:
        ValueError: missing calibration entries, or ``points`` not N x 3 or N x 4.
    """
    points = np.asarray(points)
    if points.ndim != 2 or points.shape[1] not in (3, 4):
        raise ValueError(f"velodyne points must be N x 4 (or N x 3), got shape {points.shape}")
    rect = _matrix(calib_cam_to_cam, ("R_rect_00", "R0_rect"), (3, 3))
    proj = _matrix(calib_cam_to_cam, ("P_rect_02", "P2"), (3, 4))
    if rect is None or proj is None:
        raise ValueError("camera calibration lacks R_rect_00 (or R0_rect) and P_rect_02 (or P2); "
                         f"found keys: {', '.join(sorted(calib_cam_to_cam)) or 'none'}")
    focal, baseline = kitti_focal_baseline(calib_cam_to_cam)
    velo_to_image = proj @ _homogeneous(rect) @ _velo_to_cam(calib_velo_to_cam)  # 3 x 4

    xyz = points[:, :3].astype(np.float64)
    image = xyz @ velo_to_image[:, :3].T + velo_to_image[:, 3]  # N x 3: (u z, v z, z)
    depth = image[:, 2]
    ahead = (xyz[:, 0] > 0) & (depth > 0)
    image, depth = image[ahead], depth[ahead]
    u = np.floor(image[:, 0] / depth + 0.5)
    v = np.floor(image[:, 1] / depth + 0.5)
    inside = (u >= 0) & (u < width) & (v >= 0) & (v < height)
    pixel = v[inside].astype(np.int64) * width + u[inside].astype(np.int64)

    nearest = np.full(height * width, np.inf)
    np.minimum.at(nearest, pixel, depth[inside])
    depth_map = np.where(np.isfinite(nearest), nearest, 0.0).reshape(height, width).astype(np.float32)
    return depth_map, depth_to_disparity(depth_map, focal, baseline)


# -- depth -------------------------------------------------------------------------------------

def read_depth_png(path: str | os.PathLike) -> np.ndarray:
    """A KITTI depth-completion 16-bit PNG (value = round(depth * 256), 0 = invalid).

    Returns:
        float32 H x W depth in metres, 0 = invalid.

    Raises:
        DataError: missing or corrupt file, or not a single-channel 16-bit PNG.
    """
    return read_png16(path, what="depth")


def write_depth_png(path: str | os.PathLike, depth: np.ndarray) -> Path:
    """Write H x W depth in metres as a KITTI 16-bit PNG (x256, 0 = invalid), atomically.

    Depths beyond 65535 / 256 (about 256 m) are clipped; <= 0, NaN and inf become 0.
    """
    return write_png16(path, depth)


def disparity_to_depth(
    disparity: np.ndarray, focal: float, baseline: float, max_depth: float | None = 80.0
) -> np.ndarray:
    """Depth from disparity: focal * baseline / disparity, capped at ``max_depth``.

    Args:
        disparity: float array (any shape) in pixels; <= 0, NaN and inf are invalid.
        focal: focal length in pixels.
        baseline: baseline in metres.
        max_depth: cap in metres (the KITTI depth metrics use 80), or None for no cap.

    Returns:
        float32 depth in metres of the same shape, 0 where the disparity is invalid.
    """
    disparity = np.asarray(disparity, dtype=np.float64)
    valid = np.isfinite(disparity) & (disparity > 0)
    depth = focal * baseline / np.where(valid, disparity, 1.0)
    if max_depth is not None:
        depth = np.minimum(depth, max_depth)
    return np.where(valid, depth, 0.0).astype(np.float32)


def depth_to_disparity(depth: np.ndarray, focal: float, baseline: float) -> np.ndarray:
    """Disparity from depth: focal * baseline / depth.

    Args:
        depth: float array (any shape) in metres; <= 0, NaN and inf are invalid.
        focal: focal length in pixels.
        baseline: baseline in metres.

    Returns:
        float32 disparity in pixels of the same shape, 0 where the depth is invalid.
    """
    depth = np.asarray(depth, dtype=np.float64)
    valid = np.isfinite(depth) & (depth > 0)
    return np.where(valid, focal * baseline / np.where(valid, depth, 1.0), 0.0).astype(np.float32)
