"""Native CPU kernels for BM, WILD, SGM and the MCN: ``kernels.c``, compiled on first use,
called by ctypes.

The hot loops of the BMVC 2017 program that BM/W reproduces (the census cost volume, both
views' winner-take-all, the second local minimum, APKR's window sums and the DSM
self-matching) read and write the volume once each in C, where the torch code beside them
(:mod:`revlight.matching.census`, :mod:`revlight.filters.confidence`) needs many passes of
small tensor operations. Both compute the same numbers: integers and winners bit for bit,
APKR's float sums up to the order of their additions (tested in ``tests/native/test_native.py``).

SGM (:mod:`revlight.matching.sgm`) runs its 4 or 8 scanline directions in two passes over
the volume instead of one Python loop of row or column steps per direction, with the pixel
costs computed where the passes need them, and its winner-take-all, sub-pixel fit and median
in C too: the torch code's float32 operations in its order, so the same volume and
disparities bit for bit with integer penalties (with ``adaptive_p2`` or non-integer ones
the directions' sums are added in another order).

The MCN (:mod:`revlight.completion.monoresmatch`) runs its refinement's correlation and
warps in C, forward and backward, and its training losses (:mod:`revlight.losses`: the
reconstruction with SSIM, berHu, the authors' smoothness) compute their value and the
gradient with respect to the disparity in one call each: the torch code's formulas, the same
numbers up to the order of float sums (``tests/native/test_native_losses.py``).

The source is compiled once per machine with the C compiler found as ``$CC``, ``cc``, ``gcc``
or ``clang`` (the one torch.compile needs too), ``-O3 -march=native`` without fast-math, into
``$REVLIGHT_NATIVE_CACHE`` (default ``~/.cache/revlight/native``), keyed by the source, the
flags, the compiler and the CPU. Work is split over ``torch.get_num_threads()`` threads, each
a ctypes call (which releases the GIL) on its own planes or rows.

Components take ``native``: ``"auto"`` (the kernels for CPU tensors where they compile, the
torch code otherwise, after one warning), ``True`` (the kernels, or an error saying why not)
or ``False`` (the torch code, which is also the one for CUDA tensors).
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import threading
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

log = logging.getLogger("revlight")

SOURCE = Path(__file__).with_name("kernels.c")
#: No fast-math: the float results must be torch's.
FLAGS = ("-O3", "-std=c99", "-shared", "-fPIC")
#: Tried first; dropped if the compiler refuses it.
NATIVE_ARCH = "-march=native"
#: Rows that the volume scans (winner-take-all, second minimum) read together from each plane.
ROW_BAND = 8
#: Largest APKR window the kernel's partial sums hold.
MAX_APKR_WINDOW = 1023

_lock = threading.Lock()
_library: ctypes.CDLL | None = None
_failure: str | None = None
_P = ctypes.c_void_p
_I = ctypes.c_int
_F = ctypes.c_float
_SIGNATURES = {
    "rl_census_box_costs": (_P, _P, _I, _I, _I, _I, _I, _I, _I, _I, _F, _P, _P, _P, _P),
    "rl_wta": (_P, _I, _I, _I, _I, _I, _I, _P, _P, _P, _P),
    "rl_second_minimum_index": (_P, _P, _I, _I, _I, _I, _I, _I, _P, _P),
    "rl_apkr_window_sums": (_P, _P, _P, _I, _I, _I, _I, _F, _I, _I, _P),
    "rl_count_between": (_P, _P, _P, _I, _I, _I, _I, _I, _P),
    "rl_median_counts": (_P, _P, _P, _I, _I, _I, _I, _I, _P, _P),
    "rl_distinct": (_P, _I, _I, _I, _I, _I, _I, _P, _P),
    "rl_census": (_P, _I, _I, _I, _I, _I, _I, _I, _P),
    "rl_sgm_pass": (_P, _P, _P, _F, _P, _I, _I, _I, _F, _F, _I, _I, _I, _P, _P, _P),
    "rl_wta_last": (_P, _I, _I, _I, _I, _I, _P, _P, _P, _P),
    "rl_subpixel": (_P, ctypes.c_int64, ctypes.c_int64, ctypes.c_int64, _I, _I, _I, _P, _I,
                    _I, _I, _P),
    "rl_median3x3_valid": (_P, _I, _I, _I, _I, _P, _P, _P),
    "rl_sgm_scratch": (_I, _I, _I, _P),
    "rl_correlation": (_P, _P, _I, _I, _I, _I, _I, _I, _I, _P, _P),
    "rl_warp_last": (_P, _P, _I, _I, _I, _I, _I, _P),
    "rl_warp_last_backward": (_P, _P, _P, _I, _I, _I, _I, _I, _P, _P),
    "rl_correlation_backward": (_P, _P, _P, _I, _I, _I, _I, _I, _I, ctypes.c_int64,
                                ctypes.c_int64, _P, _P, _P),
    "rl_photometric": (_P, _P, _P, _P, _I, _I, _I, _F, _F, _I, _I, _P, _P, _P),
    "rl_berhu": (_P, _P, ctypes.c_int64, _F, _I, _P, _P, _P),
    "rl_smoothness_raw": (_P, _P, _P, _I, _I, _I, _P, _P, _P),
}


def check_native(native: bool | str, name: str = "native") -> bool | str:
    """The value if it is True, False or "auto", else ValueError."""
    if native not in (True, False, "auto") or (native != "auto" and not isinstance(native, bool)):
        raise ValueError(f"{name} must be true, false or 'auto', got {native!r}")
    return native


def _compiler() -> str | None:
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def _cpu_signature() -> str:
    try:
        text = Path("/proc/cpuinfo").read_text()
        lines = [line for line in text.splitlines() if line.startswith(("flags", "model name"))]
        return "\n".join(sorted(set(lines)))
    except OSError:
        return platform.processor() or platform.machine()


def _cache_dir() -> Path:
    root = os.environ.get("REVLIGHT_NATIVE_CACHE")
    if root:
        return Path(root)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "revlight" / "native"


def _build(compiler: str, rebuild: bool = False) -> Path:
    """The compiled library's path, compiling it (atomically) if the cache lacks it, or
    again with ``rebuild`` (a cached file that does not load)."""
    source = SOURCE.read_bytes()
    errors = []
    for arch in ((NATIVE_ARCH,), ()):
        flags = (*FLAGS, *arch)
        key = hashlib.sha256(b"\0".join(
            [source, " ".join(flags).encode(), compiler.encode(), _cpu_signature().encode(),
             platform.machine().encode()])).hexdigest()[:16]
        target = _cache_dir() / f"kernels-{key}.so"
        if target.exists() and not rebuild:
            return target
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(suffix=".so", dir=target.parent)
        os.close(fd)
        try:
            run = subprocess.run([compiler, *flags, str(SOURCE), "-o", tmp, "-lm"],
                                 capture_output=True, text=True, timeout=300)
            if run.returncode == 0:
                os.replace(tmp, target)
                return target
            errors.append(f"{' '.join(flags)}: {run.stderr.strip()[-500:]}")
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    raise RuntimeError("; ".join(errors))


def library() -> ctypes.CDLL | None:
    """The loaded kernels, compiled on the first call; None (and :func:`failure` says why)
    where no C compiler builds them."""
    global _library, _failure
    with _lock:
        if _library is not None or _failure is not None:
            return _library
        compiler = _compiler()
        if compiler is None:
            _failure = "no C compiler found ($CC, cc, gcc or clang)"
            return None
        try:
            path = _build(compiler)
            try:
                lib = ctypes.CDLL(str(path))
            except OSError as error:  # a cached file cut short or corrupt: built again, once
                log.warning("the cached native kernels %s do not load (%s): compiling them "
                            "again", path, error)
                lib = ctypes.CDLL(str(_build(compiler, rebuild=True)))
        except (OSError, RuntimeError, subprocess.SubprocessError) as error:
            _failure = f"compiling {SOURCE.name} with {compiler} failed: {error}"
            return None
        for name, argtypes in _SIGNATURES.items():
            function = getattr(lib, name)
            function.argtypes = argtypes
            function.restype = None
        _library = lib
        return lib


def failure() -> str | None:
    """Why the kernels are unavailable, or None (after :func:`library` was called)."""
    return _failure


def use(native: bool | str, *tensors: Tensor) -> bool:
    """Whether to run the native kernels on these tensors.

    ``False``: no. ``"auto"``: where every tensor is on the CPU and the kernels load (a
    warning, once, when they do not). ``True``: as ``"auto"``, but an error when they cannot.
    Never while ``torch.compile`` traces: the compiler sees the torch code, which it can
    fuse, rather than calls it cannot look into.

    Raises:
        RuntimeError: ``native=True`` and a tensor is not on the CPU, or no kernels.
    """
    check_native(native)
    if native is False or torch.compiler.is_compiling():
        return False
    if any(t.device.type != "cpu" for t in tensors):
        if native is True:
            raise RuntimeError("native=true needs CPU tensors; use native=auto on other devices")
        return False
    had_failed = _failure is not None
    if library() is None:
        if native is True:
            raise RuntimeError(f"native=true but the native kernels are unavailable: {_failure}")
        if not had_failed:
            warnings.warn(f"revlight's native kernels are unavailable, the torch code runs "
                          f"instead: {_failure}", RuntimeWarning, stacklevel=3)
        return False
    return True


def _split(total: int) -> list[tuple[int, int]]:
    """[0, total) in at most torch.get_num_threads() contiguous, nearly equal parts."""
    parts = max(1, min(torch.get_num_threads(), total))
    bounds = [total * i // parts for i in range(parts + 1)]
    return [(a, b) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


_pool: ThreadPoolExecutor | None = None


def _forget_pool() -> None:
    """A forked child has none of its parent's threads: it starts its own pool."""
    global _pool
    _pool = None


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool)


def _parallel(job, parts: list) -> list:
    """job(part) for every part, on the pool's threads when there are several (the calling
    thread takes the first part).

    A job must not run torch operations: a torch op that parallelises (a fill, arithmetic)
    on a pool thread starts a second OpenMP team in the process, and every later torch op
    of the main thread then runs slower (the pipeline's trainings after BM/W;
    ``docs/benchmarks.md``). Jobs take their scratch from :func:`_scratch` (numpy) instead."""
    global _pool
    if len(parts) <= 1:
        return [job(part) for part in parts]
    with _lock:
        if _pool is None or _pool._max_workers < len(parts) - 1:
            _pool = ThreadPoolExecutor(max_workers=max(len(parts) - 1, 1),
                                       thread_name_prefix="revlight-native")
        pool = _pool
    futures = [pool.submit(job, part) for part in parts[1:]]
    first = job(parts[0])
    return [first, *(future.result() for future in futures)]


def _by_rows(batch: int, height: int, call) -> None:
    """``call(b, y0, y1)`` for every image b, its rows split over the threads."""
    for b in range(batch):
        _parallel(lambda part, b=b: call(b, *part), _split(height))


def _ptr(t: Tensor | np.ndarray) -> int:
    return t.ctypes.data if isinstance(t, np.ndarray) else t.data_ptr()


def _scratch(n: int | tuple[int, ...], dtype: type, fill: int | None = None) -> np.ndarray:
    """A job's scratch buffer: numpy, which never starts a thread team (see _parallel)."""
    return np.empty(n, dtype=dtype) if fill is None else np.full(n, fill, dtype=dtype)


def _storage_users(tensor: Tensor) -> tuple[int, int] | None:
    """Who holds ``tensor``'s storage: the count of its tensors and storage handles, and the
    Python references to its storage object (a user may hold that object itself, which
    torch then hands out again rather than a new one). None: torch cannot count them."""
    count = getattr(torch._C, "_storage_Use_Count", None)
    if count is None:
        return None
    try:
        storage = tensor.untyped_storage()
        return int(count(storage._cdata)), sys.getrefcount(storage)
    except (AttributeError, RuntimeError, TypeError):
        return None


class Buffers:
    """Large results (cost volumes) written into memory kept from earlier calls.

    A fresh 360 MB volume (KITTI's size, 193 candidates) costs a page fault for each of its
    4 KiB pages at its first write, longer than BM's kernel takes to fill it
    (``docs/benchmarks.md``); a kept one costs nothing. :meth:`empty` hands out a new
    tensor on the storage of a kept buffer of that shape and dtype that nothing else
    references any more (no tensor, view, numpy array or storage object made from an
    earlier result is alive), or a fresh one that it keeps, at most ``keep`` of them (two:
    a caller that holds the last result while asking for the next one alternates between
    two buffers). A result is thus never written while anything can read it. Where torch cannot count the users of a storage, every call gets
    fresh memory. Copies and pickles of the owner start with none kept.
    """

    def __init__(self, keep: int = 2) -> None:
        self.keep = keep
        self._kept: list[tuple[Tensor, tuple[int, int]]] = []  # (buffer, users alone)

    def __getstate__(self) -> dict:
        return {"keep": self.keep, "_kept": []}

    def empty(self, shape: tuple[int, ...], dtype: torch.dtype = torch.float32) -> Tensor:
        """A tensor of ``shape`` and ``dtype`` on the CPU, its contents undefined."""
        shape = tuple(shape)
        for buffer, alone in self._kept:
            if (tuple(buffer.shape) == shape and buffer.dtype == dtype
                    and _storage_users(buffer) == alone):
                return buffer.view(shape)
        fresh = torch.empty(shape, dtype=dtype)
        alone = _storage_users(fresh)
        if alone is None:
            return fresh
        # Drop the kept buffers of other shapes, then the oldest, to make room for this one.
        self._kept = [k for k in self._kept if tuple(k[0].shape) == shape and k[0].dtype == dtype]
        del self._kept[:max(0, len(self._kept) - self.keep + 1)]
        self._kept.append((fresh, alone))
        return fresh.view(shape)


def _codes(codes: Tensor) -> Tensor:
    if codes.dtype != torch.int32 or codes.dim() != 4 or codes.shape[1] != 1:
        raise ValueError(f"census codes must be int32 B x 1 x H x W, got {codes.dtype} "
                         f"{tuple(codes.shape)}")
    return codes.contiguous()


def census_volume(left: Tensor, right: Tensor, ncand: int, block: int, scale: float,
                  buffers: Buffers | None = None) -> Tensor:
    """:func:`revlight.matching.census.census_cost_volume` with ``edges="authors"``.

    Args:
        left, right: B x 1 x H x W int32 census codes.
        ncand: number of candidates (max_disp + 1).
        block: odd box side.
        scale: factor of every cost (float32 multiply).
        buffers: where the volume's memory comes from (fresh memory when None).

    Returns:
        B x ncand x H x W float32, contiguous.
    """
    lib = library()
    left, right = _codes(left), _codes(right)
    batch, _, height, width = left.shape
    shape = (batch, ncand, height, width)
    cost = buffers.empty(shape) if buffers is not None else torch.empty(shape)
    for b in range(batch):
        lc, rc, out = left[b, 0], right[b, 0], cost[b]

        def job(part, lc=lc, rc=rc, out=out):
            d0, d1 = part
            ring, acc = _scratch(block * width, np.int32), _scratch(2 * width, np.int32)
            lib.rl_census_box_costs(_ptr(lc), _ptr(rc), height, width, block // 2, d0, d1,
                                    0, width, 0, scale, _ptr(ring), _ptr(acc), _ptr(out[d0]),
                                    None)

        _parallel(job, _split(ncand))
    return cost


def census_self_min(codes: Tensor, radius: int, block: int) -> Tensor:
    """The lowest integer box cost of each pixel against itself shifted by s, over
    0 < |s| <= radius, a column outside the image being column 0 (``edges="authors"``).

    Each positive shift's sums serve the negative one too: the box of x at -s holds the
    pairs of cells of the box of x + s at +s, wherever neither reaches outside the image
    (r <= x < W - s - r); only the columns outside that range are summed at -s.

    Returns:
        B x 1 x H x W int32 (unscaled sums).
    """
    lib = library()
    codes = _codes(codes)
    batch, _, height, width = codes.shape
    r = block // 2
    best = torch.empty(codes.shape, dtype=torch.int32)
    for b in range(batch):
        image = codes[b, 0]

        def job(part, image=image):
            mine = _scratch((height, width), np.int32, fill=np.iinfo(np.int32).max)
            ring, acc = _scratch(block * width, np.int32), _scratch(2 * width, np.int32)

            def sums(d, c0, c1, mirror):
                lib.rl_census_box_costs(_ptr(image), _ptr(image), height, width, r, d, d + 1,
                                        c0, c1, mirror, 1.0, _ptr(ring), _ptr(acc), None,
                                        _ptr(mine))

            for s in range(part[0] + 1, part[1] + 1):
                sums(s, 0, width, 1)
                lo, hi = min(r, width), width - s - r
                if hi > lo:
                    sums(-s, 0, lo, 0)
                    sums(-s, hi, width, 0)
                else:
                    sums(-s, 0, width, 0)
            return mine

        mins = _parallel(job, _split(radius))
        best[b, 0] = torch.from_numpy(np.stack(mins).min(0))
    return best


def _volume(cost: Tensor, channels_last: bool = False) -> Tensor:
    """A float32 B x (D+1) x H x W volume, contiguous in its layout: candidates outermost,
    or innermost with ``channels_last`` (returned as its B x H x W x (D+1) permutation)."""
    if cost.dtype != torch.float32 or cost.dim() != 4:
        raise ValueError(f"a cost volume must be float32 B x (D+1) x H x W, got {cost.dtype} "
                         f"{tuple(cost.shape)}")
    return (cost.permute(0, 2, 3, 1) if channels_last else cost).contiguous()


def winner_take_all(cost: Tensor) -> tuple[Tensor, Tensor]:
    """Both views' disparities of a volume, as :func:`revlight.matching.base.winner_take_all`.

    Returns:
        (left, right), B x 1 x H x W float32 each.
    """
    cost = _volume(cost)
    return _winners(library().rl_wta, cost, *cost.shape, band=ROW_BAND)


def _winners(kernel: Any, volume: Tensor, batch: int, ncand: int, height: int,
             width: int, band: int | None = None) -> tuple[Tensor, Tensor]:
    """Both views' disparities from ``kernel`` (``rl_wta``, which reads the rows in bands
    of ``band``, or ``rl_wta_last``, band None) on the contiguous ``volume`` of ``batch`` x
    ``ncand`` candidates x ``height`` x ``width``, in the kernel's layout, split over threads
    by rows."""
    left = torch.empty(batch, 1, height, width, dtype=torch.float32)
    right = torch.empty_like(left)
    cells = width if band is None else 2 * band * width
    banded = () if band is None else (band,)

    def call(b: int, y0: int, y1: int) -> None:
        best, arg = _scratch(cells, np.float32), _scratch(cells, np.int32)
        kernel(_ptr(volume[b]), ncand, height, width, y0, y1, *banded, _ptr(left[b]),
               _ptr(right[b]), _ptr(best), _ptr(arg))

    _by_rows(batch, height, call)
    return left, right


def second_minimum_index(cost: Tensor, own: Tensor) -> Tensor:
    """:func:`revlight.filters.confidence.second_minimum_index` given each pixel's own
    candidate ``own`` (B x 1 x H x W long in 0..D).

    Returns:
        B x 1 x H x W long.
    """
    lib = library()
    cost = _volume(cost)
    own = own.to(torch.int64).contiguous()
    batch, ncand, height, width = cost.shape
    out = torch.empty(own.shape, dtype=torch.int64)

    def call(b: int, y0: int, y1: int) -> None:
        best = _scratch(ROW_BAND * width, np.float32)
        lib.rl_second_minimum_index(_ptr(cost[b]), _ptr(own[b]), ncand, height, width,
                                    y0, y1, ROW_BAND, _ptr(out[b]), _ptr(best))

    _by_rows(batch, height, call)
    return out


def apkr_window_sums(cost: Tensor, c1: Tensor, c2: Tensor, window: int, eps: float) -> Tensor:
    """The sums of :func:`revlight.filters.confidence.apkr_at_centre` over each window's
    in-image pixels: ``(cost[c2(p), q] + eps) / (cost[c1(p), q] + eps)``.

    Args:
        cost: B x (D+1) x H x W float32.
        c1, c2: B x 1 x H x W long candidates in 0..D.
        window: odd side, at most :data:`MAX_APKR_WINDOW`.
        eps: the epsilon of both costs.

    Returns:
        B x 1 x H x W float32.
    """
    if window > MAX_APKR_WINDOW:
        raise ValueError(f"the native APKR takes windows up to {MAX_APKR_WINDOW}, got {window}")
    lib = library()
    cost = _volume(cost)
    c1 = c1.to(torch.int64).contiguous()
    c2 = c2.to(torch.int64).contiguous()
    batch, ncand, height, width = cost.shape
    out = torch.empty(c1.shape, dtype=torch.float32)

    def call(b: int, y0: int, y1: int) -> None:
        lib.rl_apkr_window_sums(_ptr(cost[b]), _ptr(c1[b]), _ptr(c2[b]), ncand, height,
                                width, window, eps, y0, y1, _ptr(out[b]))

    _by_rows(batch, height, call)
    return out


def _maps(*maps: Tensor) -> list[Tensor]:
    shape = maps[0].shape
    for m in maps:
        if m.dim() != 4 or m.shape[1] != 1 or m.shape != shape:
            raise ValueError(f"maps must be B x 1 x H x W of one shape, got {tuple(m.shape)}")
    return [m.to(torch.float32).contiguous() for m in maps]


def count_between(padded: Tensor, lo: Tensor, hi: Tensor, window: int) -> Tensor:
    """For each pixel, the values s of its window with ``lo < s < hi`` (DA's agreement).

    Args:
        padded: B x 1 x (H + window - 1) x (W + window - 1) float32, NaN where no pixel
            counts.
        lo, hi: B x 1 x H x W float32 bounds of each pixel.
        window: odd window side.

    Returns:
        B x 1 x H x W int32.
    """
    lib = library()
    lo, hi = _maps(lo, hi)
    padded = padded.to(torch.float32).contiguous()
    batch, _, height, width = lo.shape
    out = torch.empty(lo.shape, dtype=torch.int32)

    def call(b: int, y0: int, y1: int) -> None:
        lib.rl_count_between(_ptr(padded[b]), _ptr(lo[b]), _ptr(hi[b]), height, width,
                             window, y0, y1, _ptr(out[b]))

    _by_rows(batch, height, call)
    return out


def median_counts(padded: Tensor, upper: Tensor, lower: Tensor, window: int
                  ) -> tuple[Tensor, Tensor]:
    """For each pixel, the values s of its window with ``s <= upper`` and with ``s < lower``
    (MED's two counts); ``padded`` as in :func:`count_between`.

    Returns:
        (at_most, below), B x 1 x H x W int32 each.
    """
    lib = library()
    upper, lower = _maps(upper, lower)
    padded = padded.to(torch.float32).contiguous()
    batch, _, height, width = upper.shape
    at_most = torch.empty(upper.shape, dtype=torch.int32)
    below = torch.empty_like(at_most)

    def call(b: int, y0: int, y1: int) -> None:
        lib.rl_median_counts(_ptr(padded[b]), _ptr(upper[b]), _ptr(lower[b]), height,
                             width, window, y0, y1, _ptr(at_most[b]),
                             _ptr(below[b]))

    _by_rows(batch, height, call)
    return at_most, below


def distinct(value: Tensor, window: int) -> Tensor:
    """For each pixel, the number of distinct values among its window's in-image pixels.

    Args:
        value: B x 1 x H x W integers >= 0 (DS's rounded disparities).
        window: odd window side.

    Returns:
        B x 1 x H x W int32.
    """
    lib = library()
    value = value.to(torch.int64).contiguous()
    if value.numel() and int(value.min()) < 0:
        raise ValueError("distinct() counts values >= 0")
    batch, _, height, width = value.shape
    maxv = int(value.max()) if value.numel() else 0
    out = torch.empty(value.shape, dtype=torch.int32)

    def call(b: int, y0: int, y1: int) -> None:
        counts = _scratch(maxv + 1, np.int32)
        lib.rl_distinct(_ptr(value[b]), height, width, window, maxv, y0, y1,
                        _ptr(counts), _ptr(out[b]))

    _by_rows(batch, height, call)
    return out


def census(grey: Tensor, window: int, inclusive: bool, zero_border: bool) -> Tensor:
    """:func:`revlight.matching.census.census_transform` of a B x 1 x H x W grey image.

    Returns:
        B x 1 x H x W int32 codes.
    """
    import torch.nn.functional as F

    lib = library()
    r = window // 2
    padded = F.pad(grey.to(torch.float32), (r, r, r, r), mode="replicate").contiguous()
    batch, _, height, width = grey.shape
    out = torch.empty(grey.shape, dtype=torch.int32)

    def call(b: int, y0: int, y1: int) -> None:
        lib.rl_census(_ptr(padded[b]), height, width, window, int(inclusive),
                      int(zero_border), y0, y1, _ptr(out[b]))

    _by_rows(batch, height, call)
    return out


def sgm_aggregate(cost: Tensor, paths: int, p1: float, p2: float,
                  grey: Tensor | None = None, mask: bool = False) -> Tensor:
    """:func:`revlight.matching.sgm.aggregate`: the sum of SGM's path costs L_r over the
    4 or 8 scanline directions.

    Two passes over each image, one forward (rows down, columns right: the directions
    (0, 1), (1, 0), (1, -1), (1, 1)) and one backward (the other four), each carrying its
    directions' states together, candidates innermost. The two passes of an image run on
    two threads at once (the images on their own threads where there are more), both
    writing the result row by row: the first there stores its sum, the second adds its own
    (so every pixel is forward + backward, whichever came first). Integer costs and
    penalties give the torch code's sums bit for bit; otherwise only the order of the
    directions' additions differs.

    Args:
        cost: B x H x W x N float32 pixel costs, all finite.
        paths: 4 or 8.
        p1, p2: the penalties (float32).
        grey: B x H x W left grey image for the adaptive P2, or None (P2 constant).
        mask: +inf at the candidates d > x (impossible in the left view) in the result.

    Returns:
        B x H x W x N float32, contiguous.
    """
    if cost.dtype != torch.float32 or cost.dim() != 4:
        raise ValueError(f"SGM costs must be float32 B x H x W x N, got {cost.dtype} "
                         f"{tuple(cost.shape)}")
    cost = cost.contiguous()
    return _sgm(cost.shape, cost, None, 0.0, paths, p1, p2, grey, mask)


def sgm_census_aggregate(left: Tensor, right: Tensor, ncand: int, impossible: float,
                         paths: int, p1: float, p2: float, grey: Tensor | None = None,
                         mask: bool = False, buffers: Buffers | None = None) -> Tensor:
    """:func:`sgm_aggregate` of the pixel costs that
    :func:`revlight.matching.sgm.pixel_costs` computes with ``block=1`` (the Hamming
    distances of left x and right x - d, ``impossible`` where x - d < 0), computed where
    the passes need them instead of read from a volume (none is stored).

    Args:
        left, right: B x 1 x H x W int32 census codes.
        ncand: number of candidates (max_disp + 1).
        impossible: the (float32) cost of the impossible candidates, and the costs' bound.
        paths, p1, p2, grey, mask: as :func:`sgm_aggregate`'s.
        buffers: where the result's memory comes from (fresh memory when None).

    Returns:
        B x H x W x ncand float32, contiguous.
    """
    left, right = _codes(left), _codes(right)
    if left.shape != right.shape:
        raise ValueError(f"census codes of two shapes: {tuple(left.shape)} and "
                         f"{tuple(right.shape)}")
    batch, _, height, width = left.shape
    return _sgm((batch, height, width, ncand), None, (left, right), impossible, paths, p1, p2,
                grey, mask, buffers)


def _sgm(shape: tuple[int, ...], cost: Tensor | None, codes: tuple[Tensor, Tensor] | None,
         impossible: float, paths: int, p1: float, p2: float, grey: Tensor | None,
         mask: bool, buffers: Buffers | None = None) -> Tensor:
    """The two passes of every image of a B x H x W x N volume, from its costs or codes."""
    lib = library()
    if paths not in (4, 8):
        raise ValueError(f"paths must be 4 or 8, got {paths!r}")
    batch, height, width, ncand = shape
    total = buffers.empty(shape) if buffers is not None else torch.empty(shape)
    if total.numel() == 0:
        return total
    if grey is not None:
        if tuple(grey.shape) != (batch, height, width):
            raise ValueError(f"grey must be B x H x W {(batch, height, width)}, got "
                             f"{tuple(grey.shape)}")
        grey = grey.to(torch.float32).contiguous()
    floats = ctypes.c_int64()
    lib.rl_sgm_scratch(height, width, ncand, ctypes.byref(floats))
    claims = _scratch((batch, height), np.int32, fill=0)
    plane, volume = height * width, height * width * ncand

    def at(t: Tensor | None, b: int, size: int) -> int | None:
        return None if t is None else _ptr(t) + t.element_size() * b * size

    images = [(at(cost, b, volume), at(None if codes is None else codes[0], b, plane),
               at(None if codes is None else codes[1], b, plane), at(grey, b, plane),
               at(total, b, volume), claims.ctypes.data + claims.itemsize * b * height)
              for b in range(batch)]
    jobs = [(b, backward) for b in range(batch) for backward in (0, 1)]

    def job(part: tuple[int, int]) -> None:
        scratch = _scratch(floats.value, np.float32)
        for b, backward in jobs[part[0]:part[1]]:
            source, codes_left, codes_right, image, target, rows = images[b]
            lib.rl_sgm_pass(source, codes_left, codes_right, impossible, image, height, width,
                            ncand, p1, p2, paths, backward, int(mask), target, rows,
                            _ptr(scratch))

    _parallel(job, _split(len(jobs)))
    return total


def winner_take_all_last(cost: Tensor) -> tuple[Tensor, Tensor]:
    """:func:`winner_take_all` of a B x (D+1) x H x W volume laid out channels-last (SGM's:
    ``cost.permute(0, 2, 3, 1)`` contiguous, copied so where it is not).

    Returns:
        (left, right), B x 1 x H x W float32 each.
    """
    volume = _volume(cost, channels_last=True)
    return _winners(library().rl_wta_last, volume, *cost.shape)


def subpixel_refine(cost: Tensor, disparity: Tensor, right: bool) -> Tensor:
    """:func:`revlight.matching.sgm.subpixel_refine` (``view="right"`` where ``right``) of
    a B x (D+1) x H x W float32 volume of any strides.

    Returns:
        B x 1 x H x W float32.
    """
    lib = library()
    if cost.dtype != torch.float32 or cost.dim() != 4:
        raise ValueError(f"a cost volume must be float32 B x (D+1) x H x W, got {cost.dtype} "
                         f"{tuple(cost.shape)}")
    (disparity,) = _maps(disparity)
    batch, ncand, height, width = cost.shape
    if disparity.shape != (batch, 1, height, width):
        raise ValueError(f"disparities must be B x 1 x H x W {(batch, 1, height, width)}, got "
                         f"{tuple(disparity.shape)}")
    _, s_d, s_y, s_x = cost.stride()
    out = torch.empty(disparity.shape, dtype=torch.float32)

    def call(b: int, y0: int, y1: int) -> None:
        lib.rl_subpixel(_ptr(cost[b]), s_d, s_y, s_x, ncand, height, width,
                        _ptr(disparity[b]), int(right), y0, y1, _ptr(out[b]))

    _by_rows(batch, height, call)
    return out


def median3x3_valid(disparity: Tensor) -> Tensor:
    """:func:`revlight.matching.sgm.median3x3_valid` of B x 1 x H x W disparities.

    Returns:
        B x 1 x H x W float32.
    """
    lib = library()
    (disparity,) = _maps(disparity)
    batch, _, height, width = disparity.shape
    out = torch.empty(disparity.shape, dtype=torch.float32)

    def call(b: int, y0: int, y1: int) -> None:
        padded = _scratch((height + 2) * (width + 2), np.float32)
        valid = _scratch((height + 2) * (width + 2), np.int32)
        lib.rl_median3x3_valid(_ptr(disparity[b]), height, width, y0, y1, _ptr(padded),
                               _ptr(valid), _ptr(out[b]))

    _by_rows(batch, height, call)
    return out


def correlation(left: Tensor, right: Tensor, max_displacement: int,
                channels_last: bool = False) -> Tensor:
    """:func:`revlight.completion.monoresmatch.correlation_1d` of float32 features.

    Args:
        left, right: B x C x H x W float32 (copied channels-first where they are not).
        max_displacement: the largest |shift|.
        channels_last: lay the result out channels-last (as a channels-last network's next
            convolution reads it) rather than channels-first.

    Returns:
        B x (2 * max_displacement + 1) x H x W float32.
    """
    lib = library()
    left, right = left.contiguous(), right.contiguous()
    batch, channels, height, width = left.shape
    shifts = 2 * max_displacement + 1
    out = torch.empty(batch, shifts, height, width, dtype=torch.float32,
                      memory_format=torch.channels_last if channels_last else
                      torch.contiguous_format)

    def call(b: int, y0: int, y1: int) -> None:
        row = _scratch(shifts * width, np.float32)
        lib.rl_correlation(_ptr(left[b]), _ptr(right[b]), channels, height, width,
                           max_displacement, y0, y1, int(channels_last), _ptr(out[b]),
                           _ptr(row))

    _by_rows(batch, height, call)
    return out


def correlation_backward(left: Tensor, right: Tensor, grad: Tensor,
                         max_displacement: int) -> tuple[Tensor, Tensor]:
    """The gradients of :func:`correlation` with respect to ``left`` and ``right``, given
    the output's ``grad`` (float32; the features channels-first, ``grad`` channels-first or
    channels-last)."""
    lib = library()
    left, right = left.contiguous(), right.contiguous()
    # a gradient with its channels innermost (a channels-last network's, or a channel slice
    # of one: the concatenation's backward) is read as it is, row by row
    last = (grad.stride(1) == 1 and grad.shape[1] > 1 and grad.stride(3) >= grad.shape[1]
            and grad.stride(2) >= grad.stride(3) * grad.shape[3])
    grad = grad if last else grad.contiguous()
    batch, channels, height, width = left.shape
    grad_left, grad_right = torch.empty_like(left), torch.empty_like(right)
    shifts = 2 * max_displacement + 1

    def call(b: int, y0: int, y1: int) -> None:
        scaled = _scratch((shifts + 1) * width if last else width, np.float32)
        lib.rl_correlation_backward(_ptr(left[b]), _ptr(right[b]), _ptr(grad[b]), channels,
                                    height, width, max_displacement, y0, y1,
                                    grad.stride(2) if last else 0, grad.stride(3) if last else 0,
                                    _ptr(grad_left[b]), _ptr(grad_right[b]), _ptr(scaled))

    _by_rows(batch, height, call)
    return grad_left, grad_right


def warp_channels_last(features: Tensor, offset: Tensor) -> Tensor:
    """:func:`revlight.completion.monoresmatch.sample_horizontal` of channels-last float32
    features (no gradient).

    Args:
        features: B x C x H x W float32, channels-last.
        offset: B x 1 x H x W float32.

    Returns:
        B x C x H x W float32, channels-last.
    """
    lib = library()
    batch, channels, height, width = features.shape
    values = features.permute(0, 2, 3, 1).contiguous()
    offset = offset.to(torch.float32).contiguous()
    out = torch.empty_like(values)

    def call(b: int, y0: int, y1: int) -> None:
        lib.rl_warp_last(_ptr(values[b]), _ptr(offset[b]), height, width, channels, y0, y1,
                         _ptr(out[b]))

    _by_rows(batch, height, call)
    return out.permute(0, 3, 1, 2)


def photometric(disparity: Tensor, target: Tensor, source: Tensor, sign: Tensor,
                alpha: float) -> tuple[Tensor, Tensor]:
    """:func:`revlight.losses.photometric` of float32 images and its gradient with respect
    to the disparity.

    Args:
        disparity: B x 1 x H x W float32.
        target, source: B x C x H x W float32 images, H and W at least 2.
        sign: B float32 signs: the source is sampled at x + sign * disparity.
        alpha: the SSIM term's weight.

    Returns:
        The loss (a float32 scalar) and its gradient, B x 1 x H x W.
    """
    lib = library()
    target, source = target.contiguous(), source.contiguous()
    disparity, sign = disparity.contiguous(), sign.to(torch.float32).contiguous()
    batch, channels, height, width = target.shape
    grad = torch.empty_like(disparity)
    sums = np.zeros(batch, dtype=np.float64)
    scale = 1.0 / (batch * channels * height * width)

    def images(part: tuple[int, int]) -> None:  # an image's rows depend on each other
        ring = _scratch(20 * channels * width + 9 * width + 16, np.float32)
        lib.rl_photometric(_ptr(target), _ptr(source), _ptr(disparity), _ptr(sign), channels,
                           height, width, alpha, scale, *part, _ptr(grad), sums.ctypes.data,
                           _ptr(ring))

    _parallel(images, _split(batch))
    return torch.tensor(sums.sum() * scale, dtype=torch.float32), grad


def berhu(pred: Tensor, target: Tensor, c_ratio: float, over_all: bool
          ) -> tuple[Tensor, Tensor]:
    """:func:`revlight.losses.berhu` of float32 maps (``c_over="all"`` where ``over_all``)
    and its gradient with respect to ``pred``, in one thread (a map of a training batch is
    too small to split).

    Returns:
        The loss (a float32 scalar, 0 where no pixel is valid) and its gradient (``pred``'s
        shape).
    """
    lib = library()
    pred, target = pred.contiguous(), target.contiguous()
    grad = torch.empty_like(pred)
    out = np.zeros(2, dtype=np.float64)
    terms = _scratch(pred.numel(), np.float32)
    lib.rl_berhu(_ptr(pred), _ptr(target), pred.numel(), c_ratio, int(over_all), _ptr(grad),
                 out.ctypes.data, _ptr(terms))
    return torch.tensor(out[0], dtype=torch.float32), grad


def smoothness_raw(disparity: Tensor, weights: tuple[Tensor, Tensor]) -> tuple[Tensor, Tensor]:
    """:func:`revlight.losses.edge_aware_smoothness_raw` of a float32 B x 1 x H x W
    disparity, given its image's weights (``revlight.losses._smoothness_weights``: two
    B x 1 x H x W float32 maps), and its gradient with respect to the disparity, in one
    thread."""
    lib = library()
    disparity = disparity.contiguous()
    wx, wy = (w.contiguous() for w in weights)
    batch, _, height, width = disparity.shape
    grad = torch.empty_like(disparity)
    out = np.zeros(1, dtype=np.float64)
    scratch = _scratch(3 * width, np.float32)
    lib.rl_smoothness_raw(_ptr(disparity), _ptr(wx), _ptr(wy), batch, height, width,
                          _ptr(grad), out.ctypes.data, _ptr(scratch))
    return torch.tensor(out[0], dtype=torch.float32), grad


def warp_channels_last_backward(features: Tensor, offset: Tensor, grad: Tensor
                                ) -> tuple[Tensor, Tensor]:
    """The gradients of :func:`warp_channels_last` with respect to ``features`` (channels-last,
    like them) and ``offset``, given the output's gradient ``grad``."""
    lib = library()
    batch, channels, height, width = features.shape
    values = features.permute(0, 2, 3, 1).contiguous()
    offset = offset.to(torch.float32).contiguous()
    upstream = grad.to(torch.float32).permute(0, 2, 3, 1).contiguous()
    grad_values, grad_offset = torch.empty_like(values), torch.empty_like(offset)

    def call(b: int, y0: int, y1: int) -> None:
        lib.rl_warp_last_backward(_ptr(values[b]), _ptr(offset[b]), _ptr(upstream[b]), height,
                                  width, channels, y0, y1, _ptr(grad_values[b]),
                                  _ptr(grad_offset[b]))

    _by_rows(batch, height, call)
    return grad_values.permute(0, 3, 1, 2), grad_offset


#: glibc's mallopt parameters (malloc.h).
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
#: Allocations below this come from the heap, which keeps what is freed (glibc's largest).
KEEP_BELOW = 32 * 1024 * 1024


def keep_freed_memory() -> bool:
    """Keep the memory torch frees for its next tensors, instead of giving it back to the
    system and faulting it in again, page by page, for the next tensor of the same size.

    With glibc's malloc, a block above its (growing) mmap threshold is mapped fresh and
    unmapped when freed, and the heap's top is trimmed back; each new activation of a
    convolution network then costs a fault at the first write of each of its 4 KiB pages
    (``benchmarks/mcn_parts.py`` times a concatenation in both kinds of memory). Here
    blocks up to :data:`KEEP_BELOW` come from the
    heap, and the heap is not trimmed: the process keeps its peak of such blocks, and reuses
    them. Larger blocks (a cost volume) are still mapped; :class:`Buffers` keeps those.

    Returns:
        Whether the setting took (False: not glibc, or it refused).
    """
    try:
        libc = ctypes.CDLL("libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    return bool(mallopt(_M_MMAP_THRESHOLD, KEEP_BELOW)) and bool(
        mallopt(_M_TRIM_THRESHOLD, 2**31 - 1))
