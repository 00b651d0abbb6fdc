"""The embedded synthetic stereo dataset: ray-cast street scenes with exact ground truth.

Every frame is a small street scene seen by a rectified pinhole pair and a LiDAR-like
scanner, rendered by ray casting in numpy:

- a ground plane (the camera ~1.65 m above it, its optical axis pitched by a degree or so, so
  the horizon lies near the middle of the image) with asphalt, lane marks and sidewalks;
- a far background of buildings (a vertical wall 40-80 m away, possibly turned by up to
  20 degrees, with a skyline) in front of a sky plane 1000 m away, so that the disparity is
  finite and positive at every pixel;
- 6-14 objects standing on the ground at 2.2-45 m: cars, vans and pedestrians (boxes, which
  show a front and a side face), poles (thin vertical cylinders, some with a sign plate),
  fronto-parallel panels and slanted walls (vertical planes turned about the vertical axis,
  so disparity varies along x).

Each surface carries a texture defined in its own surface coordinates, in metres, so both
views see the same texture on the same 3D point: rich (multi-octave value noise), nearly
uniform (low-contrast paint), or repetitive (stripes, checkerboards, window grids). Shading is
view-independent (ambient + sun), so the two views differ only by geometry and by the
photometric changes applied after rendering (a per-view gain and bias, Gaussian noise).

Conventions: the world frame is the left camera's frame levelled (x right, y down, z
forward), the ground is the plane y = camera height; the camera is pitched about x; the right
camera sits ``baseline`` metres along +x, so a left pixel at x matches the right pixel at
x - d with d = focal * baseline / Z. Pixel centres lie at integer coordinates. Images are
rendered from rays through the pixel centres with textures band-limited to the pixel
footprint (a cheap mip-map); pixels next to a change of surface or face (object outlines,
box edges, the skyline) are rendered from ``supersample`` x ``supersample`` subsamples and
area-averaged. The disparity maps come from the rays through the pixel centres, so they are
exact there.

At the default 128 x 384 (focal = 384 * 721.5377 / 1242 = 223.1 px, baseline 0.54 m, so
d = 120.5 / Z): sky 0.12 px, buildings 1.2-3 px, the ground from ~0 at the horizon to
~19-23 px at the bottom row, objects up to 55 px (no surface is nearer than 2.2 m); over
100 frames the largest disparity of a frame has median 35 px, 90th percentile 46 px.

The dataset written by :func:`write_synth` uses the KITTI 2015 layout (see its docstring).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from revlight.data.io import (
    DataError,
    atomic_write_text,
    write_disparity,
    write_image,
    write_png16,
    write_simple_calib,
)

#: Bump when the renderer changes what it draws: a manifest of another version is stale.
SYNTH_VERSION = 2

#: Texture sets of :func:`render_frame`: the dataset's (``mixed``) and all-textured (``rich``).
TEXTURES = ("mixed", "rich")

#: KITTI's focal length (721.5377 px) per image width (1242 px): the default focal scales with it.
KITTI_FOCAL_PER_WIDTH = 721.5377 / 1242.0
#: Default stereo baseline (KITTI, metres).
DEFAULT_BASELINE = 0.54
#: Camera height above the ground (metres).
CAMERA_HEIGHT = 1.65
#: The LiDAR's origin in the left camera's (levelled) frame: 0.1 m left, 0.08 m up, 0.27 m
#: behind, roughly KITTI's Velodyne-to-camera offset. The offset makes points hidden from the
#: camera visible to the LiDAR; they bleed through at foreground edges, as on KITTI.
LIDAR_ORIGIN = (-0.10, -0.08, -0.27)
#: Beams like a Velodyne HDL-64E, squeezed into this camera's field of view: the upper half
#: span [+2, -6.4] degrees and the lower half (-6.4, -19] degrees (denser near the horizon).
LIDAR_ELEVATIONS_DEG = (2.0, -6.4, -19.0)
#: At the default focal (384 px wide images): 64 beams, each sampled every 3 degrees of
#: azimuth, which gives ~5 % of the pixels below the horizon a point. The scanner's
#: resolution scales with the focal length (beams and azimuth steps), so the density per
#: pixel stays about the same at other sizes.
LIDAR_BEAMS = 64
LIDAR_AZIMUTH_STEP_DEG = 3.0
#: Half of the scanned azimuth range (degrees); the camera sees +-40.7 degrees.
LIDAR_HALF_FOV_DEG = 46.0
#: Range noise of the LiDAR (metres, standard deviation) and its longest range (metres).
LIDAR_RANGE_NOISE = 0.015
LIDAR_MAX_RANGE = 120.0
#: Nearest depth any object surface may have (metres): keeps the disparity below ~55 px at
#: the default size.
NEAREST_DEPTH = 2.2
#: Depth of the sky plane (metres): the background is far but finite.
SKY_DEPTH = 1000.0
#: The files of one frame: folder -> suffix (KITTI 2015 names where KITTI has them).
FRAME_FILES = {
    "image_2": ".png", "image_3": ".png", "disp_occ_0": ".png", "disp_noc_0": ".png",
    "obj_map": ".png", "lidar_0": ".png", "calib": ".txt",
}
SPLITS = ("training", "testing")
MANIFEST = "synth.json"
PARTIAL = "synth.partial.json"

_SKY, _GROUND, _WALL, _FIRST_OBJECT = 0, 1, 2, 3
_NOISE_TABLE = 256  # value-noise lattice tables are _NOISE_TABLE x _NOISE_TABLE, periodic
_N_TABLES = 6


def default_focal(width: int) -> float:
    """The KITTI focal length scaled to an image ``width`` pixels wide."""
    return float(width) * KITTI_FOCAL_PER_WIDTH


# --------------------------------------------------------------------------------------
# Textures: functions of surface coordinates (s, q) in metres and the footprint fp (metres
# per rendered pixel, for anti-aliasing: detail finer than the footprint fades to its mean).


def _value_noise(table: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Smooth value noise in [0, 1] at lattice coordinates (x, y), periodic over the table."""
    n = _NOISE_TABLE
    xf, yf = np.floor(x), np.floor(y)
    fx, fy = x - xf, y - yf
    fx = fx * fx * (3.0 - 2.0 * fx)
    fy = fy * fy * (3.0 - 2.0 * fy)
    ix = xf.astype(np.int64) & (n - 1)
    iy = yf.astype(np.int64) & (n - 1)
    ix1, iy1 = (ix + 1) & (n - 1), (iy + 1) & (n - 1)
    row0, row1 = iy * n, iy1 * n
    a = table[row0 + ix] + (table[row0 + ix1] - table[row0 + ix]) * fx
    b = table[row1 + ix] + (table[row1 + ix1] - table[row1 + ix]) * fx
    return a + (b - a) * fy


def _fbm(tables: np.ndarray, spec: dict, s: np.ndarray, q: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """Multi-octave value noise, zero mean, roughly in [-0.5, 0.5]; octaves finer than the
    footprint fade out (a cheap mip-map)."""
    total = np.zeros_like(s)
    norm = 0.0
    freq = spec["freq"]
    for k in range(spec["octaves"]):
        weight = spec["gain"] ** k
        norm += weight
        fade = np.clip(2.0 - 4.0 * freq * fp, 0.0, 1.0)  # 1 below 1/4 cycle per pixel, 0 above 1/2
        if np.any(fade > 0):
            ox, oy = spec["offsets"][k]
            noise = _value_noise(tables[(spec["table"] + k) % len(tables)], s * freq + ox, q * freq + oy)
            total += weight * fade * (noise - 0.5)
        freq *= 2.0
    return total / norm


def _square(x: np.ndarray, period: float, fp: np.ndarray) -> np.ndarray:
    """An anti-aliased square wave in [-1, 1] of the given period (metres)."""
    sharp = period / (2.0 * math.pi * np.maximum(fp, 1e-6))
    fade = np.clip(period / np.maximum(fp, 1e-6) / 2.0 - 1.0, 0.0, 1.0)
    return np.clip(np.sin(2.0 * math.pi * x / period) * sharp, -1.0, 1.0) * fade


def _pulse(x: np.ndarray, period: float, lo: float, hi: float, fp: np.ndarray) -> np.ndarray:
    """Anti-aliased indicator of frac(x / period) in [lo, hi], in [0, 1]."""
    frac = x / period - np.floor(x / period)
    inside = np.minimum(frac - lo, hi - frac) * period  # metres from the nearest edge
    value = np.clip(inside / np.maximum(fp, 1e-6) + 0.5, 0.0, 1.0)
    fade = np.clip(period / np.maximum(fp, 1e-6) / 2.0 - 1.0, 0.0, 1.0)
    return value * fade + (hi - lo) * (1.0 - fade)


def _texture(spec: dict, s: np.ndarray, q: np.ndarray, fp: np.ndarray, tables: np.ndarray) -> np.ndarray:
    """RGB (N x 3, float32) of a texture ``spec`` at surface coordinates (s, q), metres."""
    kind = spec["kind"]
    c0, c1 = spec["c0"], spec["c1"]
    angle = spec.get("angle", 0.0)
    if angle:
        ca, sa = math.cos(angle), math.sin(angle)
        s, q = ca * s - sa * q, sa * s + ca * q
    s = s + spec.get("shift", 0.0)
    if kind in ("noise", "uniform"):
        value = 0.5 + spec["contrast"] * _fbm(tables, spec, s, q, fp)
        out = c0 + (c1 - c0) * np.clip(value, 0.0, 1.0)[:, None]
    else:
        if kind == "stripes":
            value = 0.5 + 0.5 * _square(s, spec["period"], fp)
        elif kind == "checker":
            value = 0.5 + 0.5 * _square(s, spec["period"], fp) * _square(q, spec["period2"], fp)
        elif kind == "grid":  # windows, tiles: cells of one colour framed by another
            margin = spec["margin"]
            value = (_pulse(s, spec["period"], margin, 1.0 - margin, fp)
                     * _pulse(q, spec["period2"], margin, 1.0 - margin, fp))
        else:  # pragma: no cover - the sampler only makes the kinds above
            raise ValueError(f"unknown texture kind {kind!r}")
        out = c0 + (c1 - c0) * value[:, None]
        if spec["contrast"] > 0:  # a little grain on the pattern
            out = out + spec["contrast"] * _fbm(tables, spec, s, q, fp)[:, None]
    return out.astype(np.float32)


def _random_colour(rng: np.random.Generator, lo: float = 0.1, hi: float = 0.9, saturation: float = 0.5) -> np.ndarray:
    grey = rng.uniform(lo, hi)
    tint = rng.uniform(-1.0, 1.0, 3) * saturation * min(grey, 1.0 - grey)
    return np.clip(grey + tint, 0.02, 0.98)


def _texture_spec(rng: np.random.Generator, kind: str, scale: float = 1.0) -> dict:
    """A random texture of ``kind``; ``scale`` stretches its features (metres)."""
    spec = {
        "kind": kind,
        "table": int(rng.integers(_N_TABLES)),
        "offsets": rng.uniform(0.0, _NOISE_TABLE, (8, 2)).astype(np.float32),
        "angle": float(rng.uniform(0.0, math.pi)) if kind in ("noise", "uniform") else 0.0,
        "shift": float(rng.uniform(-50.0, 50.0)),
        "octaves": 4,
        "gain": 0.55,
        "freq": 1.0,
        "contrast": 0.0,
    }
    base = _random_colour(rng)
    if kind == "noise":
        spec.update(c0=_random_colour(rng, 0.05, 0.5), c1=_random_colour(rng, 0.5, 0.95),
                    freq=float(rng.uniform(0.8, 4.0) / scale), octaves=int(rng.integers(5, 8)),
                    gain=float(rng.uniform(0.65, 0.85)), contrast=float(rng.uniform(0.8, 1.6)))
    elif kind == "uniform":
        amp = float(rng.uniform(0.01, 0.04))
        spec.update(c0=np.clip(base - amp, 0, 1), c1=np.clip(base + amp, 0, 1), freq=float(rng.uniform(0.5, 2.0)),
                    octaves=2, gain=0.5, contrast=1.0)
    else:
        c1 = _random_colour(rng)
        # repetitive patterns keep a clear contrast between their two colours
        if np.abs(c1 - base).mean() < 0.25:
            c1 = np.clip(1.0 - base, 0.02, 0.98)
        spec.update(c0=base, c1=c1, period=float(rng.uniform(0.12, 0.6) * scale),
                    period2=float(rng.uniform(0.12, 0.6) * scale), margin=float(rng.uniform(0.1, 0.3)),
                    freq=float(rng.uniform(2.0, 6.0) / scale), octaves=3,
                    contrast=float(rng.uniform(0.0, 0.15)))
    spec["c0"] = np.asarray(spec["c0"], np.float32)
    spec["c1"] = np.asarray(spec["c1"], np.float32)
    return spec


# --------------------------------------------------------------------------------------
# Geometry. Rays: a common origin O (3,) and directions D (N x 3), world frame; a hit at
# parameter t is O + t D. Camera rays use directions with a unit camera-z component, so t is
# the depth Z along the optical axis.


def _height(scene: "_Scene", p_y: np.ndarray) -> np.ndarray:
    return scene.camera_height - p_y


@dataclass
class _Plane:
    """A vertical rectangle standing on the ground: centre (cx, cz) of its bottom edge, turned
    by ``yaw`` about the vertical axis (0 = fronto-parallel), from height ``bottom`` to
    ``top`` above the ground."""

    cx: float
    cz: float
    yaw: float
    width: float
    bottom: float
    top: float
    label: int
    tex: dict
    two_sided: bool = True

    def __post_init__(self) -> None:
        self.e = np.array([math.cos(self.yaw), 0.0, math.sin(self.yaw)])
        self.n = np.array([-math.sin(self.yaw), 0.0, math.cos(self.yaw)])

    def corners(self, ground_y: float) -> np.ndarray:
        c = np.array([self.cx, ground_y, self.cz])
        out = []
        for side in (-0.5, 0.5):
            for h in (self.bottom, self.top):
                out.append(c + side * self.width * self.e - np.array([0.0, h, 0.0]))
        return np.array(out)

    def intersect(self, scene: "_Scene", o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = np.array([self.cx, scene.camera_height, self.cz])
        denom = d @ self.n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((c - o) @ self.n) / denom
        p = o + t[:, None] * d
        s = (p - c) @ self.e
        h = _height(scene, p[:, 1])
        ok = (np.abs(s) <= 0.5 * self.width) & (h >= self.bottom) & (h <= self.top) & (t > 1e-9)
        return np.where(ok, t, np.inf), np.zeros(len(t), np.int8)

    def surface(self, scene: "_Scene", p: np.ndarray, face: np.ndarray):
        c = np.array([self.cx, scene.camera_height, self.cz])
        s = (p - c) @ self.e
        return s, _height(scene, p[:, 1]), np.broadcast_to(self.n, p.shape)


@dataclass
class _Box:
    """A box standing on the ground: footprint centre (cx, cz), turned by ``yaw``, half sizes
    ``ax`` (local x, its width) and ``az`` (local z, its length), ``height`` tall."""

    cx: float
    cz: float
    yaw: float
    ax: float
    az: float
    height: float
    label: int
    tex: dict
    band: tuple | None = None  # (low, high, colour): a window band on the vertical faces
    two_sided: bool = False

    def __post_init__(self) -> None:
        self.ex = np.array([math.cos(self.yaw), 0.0, math.sin(self.yaw)])
        self.ez = np.array([-math.sin(self.yaw), 0.0, math.cos(self.yaw)])

    def corners(self, ground_y: float) -> np.ndarray:
        c = np.array([self.cx, ground_y, self.cz])
        out = []
        for sx in (-1, 1):
            for sz in (-1, 1):
                for h in (0.0, self.height):
                    out.append(c + sx * self.ax * self.ex + sz * self.az * self.ez - np.array([0.0, h, 0.0]))
        return np.array(out)

    def intersect(self, scene: "_Scene", o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = np.array([self.cx, scene.camera_height, self.cz])
        rel = o - c
        lo_hi = ((-self.ax, self.ax), (-self.height, 0.0), (-self.az, self.az))
        axes = (self.ex, np.array([0.0, 1.0, 0.0]), self.ez)
        t_near, t_far, entry = None, None, None
        for k, (axis, (lo, hi)) in enumerate(zip(axes, lo_hi)):
            dk = d @ axis
            dk = np.where(np.abs(dk) < 1e-12, 1e-12, dk)
            ok = rel @ axis
            t1, t2 = (lo - ok) / dk, (hi - ok) / dk
            tmin, tmax = np.minimum(t1, t2), np.maximum(t1, t2)
            # entering face: 2k for the low side (direction positive), 2k + 1 for the high side
            face = np.where(dk > 0, 2 * k, 2 * k + 1).astype(np.int8)
            if t_near is None:
                t_near, t_far, entry = tmin, tmax, face
            else:
                entry = np.where(tmin > t_near, face, entry)
                t_near, t_far = np.maximum(t_near, tmin), np.minimum(t_far, tmax)
        ok = (t_near <= t_far) & (t_near > 1e-9)
        return np.where(ok, t_near, np.inf), entry

    def surface(self, scene: "_Scene", p: np.ndarray, face: np.ndarray):
        c = np.array([self.cx, scene.camera_height, self.cz])
        rel = p - c
        lx, lz = rel @ self.ex, rel @ self.ez
        h = _height(scene, p[:, 1])
        # faces 0/1: local -x/+x (texture along z), 4/5: local -z/+z (along x), 2: top
        s = np.where(face <= 1, lz, lx) + 7.0 * face
        q = np.where(face == 2, lz, h)
        normals = np.stack([-self.ex, self.ex, np.array([0.0, -1.0, 0.0]), np.array([0.0, 1.0, 0.0]),
                            -self.ez, self.ez])
        return s, q, normals[face]


@dataclass
class _Cylinder:
    """A vertical cylinder (a pole) standing on the ground at (cx, cz)."""

    cx: float
    cz: float
    radius: float
    height: float
    label: int
    tex: dict
    two_sided: bool = False

    def corners(self, ground_y: float) -> np.ndarray:
        r = self.radius
        return np.array([[self.cx + sx * r, ground_y - h, self.cz + sz * r]
                         for sx in (-1, 1) for sz in (-1, 1) for h in (0.0, self.height)])

    def intersect(self, scene: "_Scene", o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ox, oz = o[0] - self.cx, o[2] - self.cz
        a = d[:, 0] ** 2 + d[:, 2] ** 2
        b = 2.0 * (ox * d[:, 0] + oz * d[:, 2])
        c = ox * ox + oz * oz - self.radius ** 2
        disc = b * b - 4.0 * a * c
        with np.errstate(invalid="ignore", divide="ignore"):
            t = (-b - np.sqrt(disc)) / (2.0 * a)
        h = _height(scene, o[1] + t * d[:, 1])
        ok = (disc >= 0) & (t > 1e-9) & (h >= 0.0) & (h <= self.height)
        return np.where(ok, t, np.inf), np.zeros(len(t), np.int8)

    def surface(self, scene: "_Scene", p: np.ndarray, face: np.ndarray):
        dx, dz = p[:, 0] - self.cx, p[:, 2] - self.cz
        s = self.radius * np.arctan2(dx, -dz)  # the seam faces away from the cameras
        normal = np.stack([dx, np.zeros_like(dx), dz], axis=1) / self.radius
        return s, _height(scene, p[:, 1]), normal


@dataclass
class _Scene:
    height: int
    width: int
    focal: float
    baseline: float
    cx: float
    cy: float
    pitch: float
    camera_height: float
    rotation: np.ndarray  # camera -> world
    tables: np.ndarray
    objects: list = field(default_factory=list)
    wall: dict = field(default_factory=dict)
    ground: dict = field(default_factory=dict)
    sky: dict = field(default_factory=dict)
    sun: np.ndarray = field(default_factory=lambda: np.array([0.0, -1.0, 0.0]))
    ambient: float = 0.6

    @property
    def horizon(self) -> float:
        """Image row of the horizon."""
        return self.cy - self.focal * math.tan(self.pitch)


def _wall_intersect(scene: _Scene, o: np.ndarray, d: np.ndarray) -> np.ndarray:
    w = scene.wall
    denom = d @ w["n"]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w["depth"] - o @ w["n"]) / denom
    p = o + t[:, None] * d
    s = p @ w["e"]
    h = _height(scene, p[:, 1])
    block = np.clip(np.searchsorted(w["edges"], s) - 1, 0, len(w["heights"]) - 1)
    ok = (t > 0) & (h >= 0) & (h <= w["heights"][block]) & np.isfinite(t)
    return np.where(ok, t, np.inf)


def _cast(scene: _Scene, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest hit of every ray: parameter t (N,), surface id (N,) and face (N,).

    Surface ids: 0 sky, 1 ground, 2 buildings, 3 + i object primitive i.
    """
    # misses make inf and nan on the way (parallel rays, no root); they compare False
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return _cast_rays(scene, o, d)


def _cast_rays(scene: _Scene, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = len(d)
    with np.errstate(divide="ignore"):
        t_best = (SKY_DEPTH - o[2]) / d[:, 2]  # every ray points forwards (d_z > 0)
    sid = np.zeros(n, np.int16)
    face = np.zeros(n, np.int8)
    down = d[:, 1] > 0
    t_ground = np.where(down, (scene.camera_height - o[1]) / np.where(down, d[:, 1], 1.0), np.inf)
    better = t_ground < t_best
    t_best[better], sid[better] = t_ground[better], _GROUND
    t_wall = _wall_intersect(scene, o, d)
    better = t_wall < t_best
    t_best[better], sid[better] = t_wall[better], _WALL
    # objects: test only the rays whose direction falls in the object's projected bounds
    u, v = d[:, 0] / d[:, 2], d[:, 1] / d[:, 2]
    for i, obj in enumerate(scene.objects):
        rel = obj.corners(scene.camera_height) - o
        if np.all(rel[:, 2] > 1e-6):
            cu, cv = rel[:, 0] / rel[:, 2], rel[:, 1] / rel[:, 2]
            idx = np.flatnonzero((u >= cu.min()) & (u <= cu.max()) & (v >= cv.min()) & (v <= cv.max()))
        else:  # pragma: no cover - objects stay in front of every origin by construction
            idx = np.arange(n)
        if idx.size == 0:
            continue
        t_obj, f_obj = obj.intersect(scene, o, d[idx])
        better = t_obj < t_best[idx]
        j = idx[better]
        t_best[j], sid[j], face[j] = t_obj[better], _FIRST_OBJECT + i, f_obj[better]
    return t_best, sid, face


def _shade(scene: _Scene, o: np.ndarray, d: np.ndarray, t: np.ndarray, sid: np.ndarray,
           face: np.ndarray, pixel_angle: float) -> np.ndarray:
    """Colours (N x 3) of the hits. Everything here depends only on the 3D point (the
    footprint is measured from the middle of the stereo rig), so both views agree."""
    # float32 is plenty for colours (and twice as fast as float64 on these arrays)
    p = (o + t[:, None] * d).astype(np.float32)
    view = p - np.array([0.5 * scene.baseline, 0.0, 0.0], np.float32)
    dist = np.sqrt(np.einsum("ij,ij->i", view, view))
    view /= dist[:, None]
    pixel_angle = np.float32(pixel_angle)
    out = np.empty((len(t), 3), np.float32)
    tables = scene.tables
    # group the rays by surface with one sort instead of one comparison pass per surface
    order = np.argsort(sid, kind="stable")
    counts = np.bincount(sid, minlength=_FIRST_OBJECT + len(scene.objects))
    stops = np.cumsum(counts)
    for k in np.flatnonzero(counts):
        m = order[stops[k] - counts[k]:stops[k]]
        pk = p[m]
        if k == _SKY:
            h = _height(scene, pk[:, 1])
            s, q = pk[:, 0], h
            normal = np.broadcast_to(np.array([0.0, 0.0, -1.0]), pk.shape)
            fp = dist[m] * pixel_angle
            elev = np.clip(h / (0.35 * SKY_DEPTH), 0.0, 1.0)[:, None]
            sky = scene.sky
            colour = sky["horizon"] + (sky["zenith"] - sky["horizon"]) * elev
            colour = colour + sky["clouds"] * _fbm(tables, sky["tex"], s / 50.0, q / 50.0, fp / 50.0)[:, None]
            out[m] = colour
            continue
        if k == _GROUND:
            normal = np.broadcast_to(np.array([0.0, -1.0, 0.0]), pk.shape)
            fp = dist[m] * pixel_angle / np.maximum(np.abs(view[m, 1]), 0.02)
            out[m] = _ground_colour(scene, pk[:, 0], pk[:, 2], fp) * _light(scene, normal, True)[:, None]
            continue
        if k == _WALL:
            w = scene.wall
            normal = np.broadcast_to(-w["n"], pk.shape)
            s = pk @ w["e"].astype(np.float32)
            q = _height(scene, pk[:, 1])
            fp = dist[m] * pixel_angle / np.maximum(np.abs(view[m] @ w["n"].astype(np.float32)), 0.05)
            block = np.clip(np.searchsorted(w["edges"], s) - 1, 0, len(w["heights"]) - 1)
            colour = np.empty((len(m), 3), np.float32)
            for b in np.unique(block):
                j = block == b
                colour[j] = _texture(w["tex"][b], s[j], q[j], fp[j], tables)
            out[m] = colour * _light(scene, normal, False)[:, None]
            continue
        obj = scene.objects[k - _FIRST_OBJECT]
        s, q, normal = (a.astype(np.float32, copy=False) for a in obj.surface(scene, pk, face[m]))
        incidence = np.abs(np.einsum("ij,ij->i", view[m], normal))
        fp = dist[m] * pixel_angle / np.maximum(incidence, 0.05)
        colour = _texture(obj.tex, s, q, fp, tables)
        if getattr(obj, "band", None) is not None:
            lo, hi, glass = obj.band
            inband = (q >= lo) & (q <= hi) & (face[m] != 2)
            colour[inband] = glass
        out[m] = colour * _light(scene, normal, obj.two_sided)[:, None]
    return out


def _light(scene: _Scene, normal: np.ndarray, two_sided: bool) -> np.ndarray:
    cosine = normal @ scene.sun
    cosine = np.abs(cosine) if two_sided else np.maximum(cosine, 0.0)
    return (scene.ambient + (1.0 - scene.ambient) * cosine).astype(np.float32)


def _ground_colour(scene: _Scene, x: np.ndarray, z: np.ndarray, fp: np.ndarray) -> np.ndarray:
    g = scene.ground
    colour = _texture(g["asphalt"], x, z, fp, scene.tables)
    if g["sidewalk"] is not None:
        side = np.abs(x - g["road_centre"]) > g["road_half"]
        if np.any(side):
            colour[side] = _texture(g["sidewalk"], x[side], z[side], fp[side], scene.tables)
    for lane_x, solid in g["lines"]:
        near = np.abs(x - lane_x) < g["line_width"] + 2.0 * fp
        if not np.any(near):
            continue
        xn, zn, fpn = x[near], z[near], fp[near]
        across = _pulse(xn - lane_x + 0.5 * g["line_width"], 100.0, 0.0, g["line_width"] / 100.0, fpn)
        along = 1.0 if solid else _pulse(zn + g["dash_phase"], g["dash_period"], 0.0, g["dash_duty"], fpn)
        paint = (across * along)[:, None]
        colour[near] = colour[near] * (1.0 - paint) + g["paint"] * paint
    return colour


# --------------------------------------------------------------------------------------
# Scene sampling.


def _sample_scene(rng: np.random.Generator, height: int, width: int, focal: float, baseline: float) -> _Scene:
    pitch = math.radians(rng.uniform(-1.0, 1.5))
    cp, sp = math.cos(pitch), math.sin(pitch)
    rotation = np.array([[1.0, 0.0, 0.0], [0.0, cp, sp], [0.0, -sp, cp]])  # camera -> world
    tables = rng.random((_N_TABLES, _NOISE_TABLE * _NOISE_TABLE), dtype=np.float32)
    scene = _Scene(height=height, width=width, focal=focal, baseline=baseline, cx=(width - 1) / 2.0,
                   cy=(height - 1) / 2.0, pitch=pitch, camera_height=CAMERA_HEIGHT + float(rng.uniform(-0.05, 0.05)),
                   rotation=rotation, tables=tables)
    sun_elev, sun_az = math.radians(rng.uniform(20, 65)), rng.uniform(-math.pi, math.pi)
    scene.sun = np.array([math.cos(sun_elev) * math.sin(sun_az), -math.sin(sun_elev),
                          math.cos(sun_elev) * math.cos(sun_az)])
    scene.ambient = float(rng.uniform(0.45, 0.7))

    # sky: a bright gradient with faint clouds
    scene.sky = {
        "horizon": np.array(rng.uniform(0.75, 0.95, 3), np.float32),
        "zenith": np.array([rng.uniform(0.3, 0.55), rng.uniform(0.45, 0.7), rng.uniform(0.7, 0.95)], np.float32),
        "clouds": float(rng.uniform(0.0, 0.25)),
        "tex": _texture_spec(rng, "noise"),
    }
    # buildings: blocks along a wall 40-80 m away, turned by up to 20 degrees
    yaw = math.radians(rng.uniform(-20, 20))
    edges = [-250.0]
    while edges[-1] < 250.0:
        edges.append(edges[-1] + rng.uniform(6.0, 22.0))
    n_blocks = len(edges) - 1
    block_tex = []
    for _ in range(n_blocks):
        kind = rng.choice(["grid", "grid", "noise", "uniform", "stripes"])
        block_tex.append(_texture_spec(rng, str(kind), scale=float(rng.uniform(3.0, 6.0))))
    scene.wall = {
        "n": np.array([math.sin(yaw), 0.0, math.cos(yaw)]),
        "e": np.array([math.cos(yaw), 0.0, -math.sin(yaw)]),
        "depth": float(rng.uniform(40.0, 80.0)),
        "edges": np.array(edges),
        # low and high blocks, and now and then a gap down to the horizon
        "heights": np.where(rng.random(n_blocks) < 0.1, 0.0, rng.uniform(3.0, 22.0, n_blocks)),
        "tex": block_tex,
    }
    # ground: asphalt, lane marks, sidewalks
    road_half = float(rng.uniform(4.0, 8.0))
    road_centre = float(rng.uniform(-1.0, 1.0))
    lines = []
    if rng.random() < 0.8:  # dashed lane lines around the camera's lane, solid road edges
        lane = float(rng.uniform(3.0, 3.7))
        offset = float(rng.uniform(-0.6, 0.6))
        lines = [(offset + (k + 0.5) * lane, False) for k in range(-3, 3)
                 if abs(offset + (k + 0.5) * lane - road_centre) < road_half - 0.8]
        lines += [(road_centre - road_half + 0.3, True), (road_centre + road_half - 0.3, True)]
    asphalt = _texture_spec(rng, "noise" if rng.random() < 0.75 else "uniform")
    grey = rng.uniform(0.2, 0.45)
    asphalt["c0"] = (grey - rng.uniform(0.05, 0.15)) * rng.uniform(0.95, 1.05, 3).astype(np.float32)
    asphalt["c1"] = np.full(3, grey + rng.uniform(0.05, 0.15), np.float32)
    if asphalt["kind"] == "noise":
        asphalt["freq"] = float(rng.uniform(0.5, 2.0))
        asphalt["octaves"] = 5
    else:  # a smooth, nearly textureless road
        asphalt["c0"], asphalt["c1"] = asphalt["c0"] * 0 + grey - 0.02, asphalt["c1"] * 0 + grey + 0.02
    scene.ground = {
        "asphalt": asphalt,
        "sidewalk": _texture_spec(rng, str(rng.choice(["grid", "checker", "noise"])), 0.8) if rng.random() < 0.7 else None,
        "road_centre": road_centre,
        "road_half": road_half,
        "lines": lines,
        "line_width": float(rng.uniform(0.1, 0.18)),
        "dash_period": float(rng.uniform(6.0, 12.0)),
        "dash_duty": float(rng.uniform(0.3, 0.5)),
        "dash_phase": float(rng.uniform(0.0, 12.0)),
        "paint": np.array(rng.uniform(0.8, 0.95, 3), np.float32),
    }
    scene.objects = _sample_objects(rng, scene)
    return scene


_KINDS = ("car", "van", "person", "pole", "panel", "slanted", "block")
_KIND_P = (0.3, 0.07, 0.1, 0.15, 0.13, 0.17, 0.08)


def _sample_objects(rng: np.random.Generator, scene: _Scene) -> list:
    """6-14 objects on the ground, footprints apart, all in front of the cameras and the wall."""
    n_objects = int(rng.integers(6, 15))
    kinds = ["car", "pole", "panel", "slanted"]
    kinds += [str(k) for k in rng.choice(_KINDS, n_objects - len(kinds), p=_KIND_P)]
    half_fov = math.atan((scene.width / 2.0) / scene.focal)
    placed: list[tuple[float, float, float]] = []  # footprint circles (x, z, r)
    prims: list = []
    label = 0
    uniform_plane = rich = False
    # most frames have a car parked close by at the side of the road, as on KITTI: the
    # nearest, largest disparities (35-55 px at the default size)
    parked = rng.random() < 0.6
    for number, kind in enumerate(kinds):
        for _ in range(60):
            if number == 0 and parked:
                z = rng.uniform(3.0, 6.0)
                x = math.copysign(rng.uniform(2.0, 4.0), rng.uniform(-1.0, 1.0))
            else:
                z = math.exp(rng.uniform(math.log(2.6), math.log(45.0)))
                x = z * math.tan(rng.uniform(-1.05, 1.05) * half_fov)
            new, radius = _make_object(rng, kind, x, z, label + 1, scene)
            if z < 8.0 and abs(x) < radius + 1.2 and not (number == 0 and parked):
                continue  # keep the lane ahead clear near the car, as on a road
            if any(math.hypot(x - px, z - pz) < radius + pr + 0.3 for px, pz, pr in placed):
                continue
            corners = np.concatenate([p.corners(scene.camera_height) for p in new])
            if corners[:, 2].min() < NEAREST_DEPTH:
                continue
            if (corners @ scene.wall["n"]).max() > scene.wall["depth"] - 1.0:
                continue
            break
        else:
            continue
        label += 1
        placed.append((x, z, radius))
        prims.extend(new)
        for p in new:
            uniform_plane |= isinstance(p, _Plane) and p.tex["kind"] == "uniform"
            rich |= p.tex["kind"] == "noise"
    # every frame holds at least one nearly uniform plane and one richly textured object
    planes = [p for p in prims if isinstance(p, _Plane) and p.bottom == 0.0]
    if planes and not uniform_plane:
        planes[0].tex = _texture_spec(rng, "uniform")
    if not rich:
        others = [p for p in prims if p.tex["kind"] != "uniform"] or prims
        if others:
            others[-1].tex = _texture_spec(rng, "noise")
    return prims


def _retexture(scene: _Scene, rng: np.random.Generator) -> None:
    """Give every surface of ``scene`` but the sky a rich noise texture (in place)."""
    scene.wall["tex"] = [_texture_spec(rng, "noise", scale=float(rng.uniform(3.0, 6.0))) for _ in scene.wall["tex"]]
    ground = scene.ground
    asphalt = _texture_spec(rng, "noise")
    asphalt["c0"], asphalt["c1"] = ground["asphalt"]["c0"], ground["asphalt"]["c1"]
    ground["asphalt"] = asphalt
    if ground["sidewalk"] is not None:
        ground["sidewalk"] = _texture_spec(rng, "noise", 0.8)
    for prim in scene.objects:
        prim.tex = _texture_spec(rng, "noise", 0.5)
        if getattr(prim, "band", None) is not None:
            prim.band = None


def _object_texture(rng: np.random.Generator, weights: tuple[float, ...], scale: float = 1.0) -> dict:
    kinds = ("noise", "uniform", "stripes", "checker", "grid")
    p = np.asarray(weights) / np.sum(weights)
    return _texture_spec(rng, str(rng.choice(kinds, p=p)), scale)


def _make_object(rng: np.random.Generator, kind: str, x: float, z: float, label: int, scene: _Scene):
    """The primitives of one object and the radius of its footprint."""
    if kind in ("car", "van", "person", "block"):
        if kind == "car":
            w, length, h = rng.uniform(1.6, 1.9), rng.uniform(3.6, 4.6), rng.uniform(1.4, 1.6)
            yaw = math.radians(rng.normal(0, 8) if rng.random() < 0.7 else rng.uniform(-90, 90))
            tex = _object_texture(rng, (0.525, 0.275, 0.1, 0.05, 0.05))
            band = (h * 0.62, h * 0.9, np.array(rng.uniform(0.05, 0.2, 3), np.float32))
        elif kind == "van":
            w, length, h = rng.uniform(1.9, 2.5), rng.uniform(4.8, 7.5), rng.uniform(2.1, 3.2)
            yaw = math.radians(rng.normal(0, 8))
            tex = _object_texture(rng, (0.5, 0.2, 0.1, 0.05, 0.15))
            band = (h * 0.6, h * 0.8, np.array(rng.uniform(0.05, 0.2, 3), np.float32)) if rng.random() < 0.5 else None
        elif kind == "person":
            w, length, h = rng.uniform(0.45, 0.65), rng.uniform(0.3, 0.45), rng.uniform(1.5, 1.9)
            yaw = rng.uniform(-math.pi, math.pi)
            tex = _object_texture(rng, (0.55, 0.15, 0.2, 0.1, 0), 0.5)
            band = None
        else:
            w, length, h = rng.uniform(1.0, 3.5), rng.uniform(1.0, 3.5), rng.uniform(1.0, 3.0)
            yaw = math.radians(rng.uniform(-60, 60))
            tex = _object_texture(rng, (0.5, 0.15, 0.15, 0.1, 0.1))
            band = None
        box = _Box(x, z, yaw, 0.5 * w, 0.5 * length, h, label, tex, band)
        return [box], 0.5 * math.hypot(w, length)
    if kind == "pole":
        r, h = rng.uniform(0.04, 0.15), rng.uniform(2.8, 6.0)
        tex = _object_texture(rng, (0.5, 0.2, 0.3, 0, 0), 0.5)
        if tex["kind"] == "stripes":
            tex["angle"] = math.pi / 2  # bands around the pole
            tex["period"] = float(rng.uniform(0.2, 0.5))
        prims = [_Cylinder(x, z, r, h, label, tex)]
        if rng.random() < 0.45:  # a sign plate near the top, facing the road
            sw = rng.uniform(0.5, 0.9)
            top = h - rng.uniform(0.0, 0.3)
            prims.append(_Plane(x, z - r - 0.03, math.radians(rng.uniform(-20, 20)), sw, top - sw, top, label,
                                _object_texture(rng, (0.5, 0.2, 0.2, 0.1, 0), 0.5)))
        return prims, max(r, 0.5)
    if kind == "panel":  # fences, billboards, walls facing the camera
        w, h = rng.uniform(0.8, 4.5), rng.uniform(0.8, 2.8)
        tex = _object_texture(rng, (0.5, 0.15, 0.15, 0.1, 0.1))
        return [_Plane(x, z, math.radians(rng.uniform(-5, 5)), w, 0.0, h, label, tex)], 0.5 * w
    # slanted wall / fence, turned away from the fronto-parallel pose
    w, h = rng.uniform(2.0, 10.0), rng.uniform(1.0, 3.5)
    yaw = math.radians(rng.uniform(25, 80)) * (1 if rng.random() < 0.5 else -1)
    tex = _object_texture(rng, (0.525, 0.125, 0.15, 0.1, 0.1))
    return [_Plane(x, z, yaw, w, 0.0, h, label, tex)], 0.5 * w


# --------------------------------------------------------------------------------------
# Rendering.


def _pixel_directions(scene: _Scene, factor: int) -> np.ndarray:
    """World directions of the rays through the pixel (sub)samples of one camera, N x 3,
    row-major, with unit camera-z component (t = depth)."""
    h, w = scene.height * factor, scene.width * factor
    xs = (np.arange(w) + 0.5) / factor - 0.5
    ys = (np.arange(h) + 0.5) / factor - 0.5
    u = (xs - scene.cx) / scene.focal
    v = (ys - scene.cy) / scene.focal
    d = np.empty((h, w, 3))
    d[..., 0] = u[None, :]
    d[..., 1] = v[:, None]
    d[..., 2] = 1.0
    return d.reshape(-1, 3) @ scene.rotation.T


def _render_view(scene: _Scene, origin: np.ndarray, d: np.ndarray, t: np.ndarray, sid: np.ndarray,
                 face: np.ndarray, factor: int) -> np.ndarray:
    """The image (H x W x 3) of one camera from its pixel-centre hits (d, t, sid, face).

    Textures are band-limited to the output resolution (their fine detail fades with the
    footprint), so a pixel showing one surface face is rendered from its centre; pixels next
    to a change of surface or face (object outlines, box edges, the skyline) are rendered
    from factor x factor subsamples and area-averaged.
    """
    h, w = scene.height, scene.width
    pixel_angle = 1.0 / scene.focal
    colour = _shade(scene, origin, d, t, sid, face, pixel_angle)
    if factor > 1:
        key = (sid.astype(np.int32) * 8 + face).reshape(h, w)
        edge = np.zeros((h, w), bool)
        across, down = key[:, 1:] != key[:, :-1], key[1:] != key[:-1]
        edge[:, 1:] |= across
        edge[:, :-1] |= across
        edge[1:] |= down
        edge[:-1] |= down
        idx = np.flatnonzero(edge)
        if idx.size:
            ys, xs = np.divmod(idx, w)
            offsets = (np.arange(factor) + 0.5) / factor - 0.5
            sub = np.empty((idx.size, factor, factor, 3))
            sub[..., 0] = (xs[:, None, None] + offsets[None, None, :] - scene.cx) / scene.focal
            sub[..., 1] = (ys[:, None, None] + offsets[None, :, None] - scene.cy) / scene.focal
            sub[..., 2] = 1.0
            sub = sub.reshape(-1, 3) @ scene.rotation.T
            t_sub, sid_sub, face_sub = _cast(scene, origin, sub)
            samples = _shade(scene, origin, sub, t_sub, sid_sub, face_sub, pixel_angle)
            colour[idx] = samples.reshape(idx.size, factor * factor, 3).mean(axis=1)
    return np.clip(colour.reshape(h, w, 3), 0.0, 1.0)


def _lidar(scene: _Scene, rng: np.random.Generator) -> np.ndarray:
    """Sparse disparity (H x W, 0 = no point) of a scanning LiDAR seen from LIDAR_ORIGIN."""
    origin = np.array(LIDAR_ORIGIN, dtype=np.float64)
    scale = scene.focal / default_focal(384)
    half_beams = max(4, int(round(LIDAR_BEAMS * scale / 2)))
    top, middle, bottom = LIDAR_ELEVATIONS_DEG
    elev = np.radians(np.concatenate([np.linspace(top, middle, half_beams),
                                      np.linspace(middle, bottom, half_beams + 1)[1:]]))
    step = math.radians(LIDAR_AZIMUTH_STEP_DEG / scale)
    half = math.radians(LIDAR_HALF_FOV_DEG)
    n_az = int(2 * half / step) + 1
    # each laser fires at its own azimuth phase (as on a real HDL-64), the whole scan a random one
    phase = (np.arange(len(elev)) * 0.6180339887 % 1.0 + rng.random()) * step
    az = -half + phase[:, None] + step * np.arange(n_az)[None, :]
    el = np.broadcast_to(elev[:, None], az.shape)
    d = np.stack([np.cos(el) * np.sin(az), -np.sin(el), np.cos(el) * np.cos(az)], axis=-1).reshape(-1, 3)
    t, sid, _ = _cast(scene, origin, d)
    keep = (sid != _SKY) & (t < LIDAR_MAX_RANGE)
    t, d = t[keep], d[keep]
    t = t + rng.normal(0.0, LIDAR_RANGE_NOISE, t.shape)
    p = (origin + t[:, None] * d) @ scene.rotation  # world -> left camera
    z = p[:, 2]
    x = np.rint(scene.focal * p[:, 0] / z + scene.cx).astype(np.int64)
    y = np.rint(scene.focal * p[:, 1] / z + scene.cy).astype(np.int64)
    disp = scene.focal * scene.baseline / z
    inside = (z > 0) & (x >= 0) & (x < scene.width) & (y >= 0) & (y < scene.height)
    x, y, disp = x[inside], y[inside], disp[inside]
    out = np.zeros((scene.height, scene.width), np.float32)
    np.maximum.at(out, (y, x), disp.astype(np.float32))  # the nearest point wins a shared pixel
    return out


def render_frame(seed: int, height: int = 128, width: int = 384, focal: float | None = None,
                 baseline: float = DEFAULT_BASELINE, *, photometric: bool = True,
                 supersample: int = 2, textures: str = "mixed") -> dict[str, Any]:
    """Render one synthetic stereo frame with exact ground truth.

    Args:
        seed: non-negative integer; the same seed gives identical arrays.
        height, width: output size in pixels.
        focal: focal length in pixels; default ``width * 721.5377 / 1242`` (KITTI, scaled).
        baseline: stereo baseline in metres.
        photometric: apply the per-view gain (U(0.9, 1.1)), bias (U(-0.03, 0.03)) and Gaussian
            noise (sigma U(0.001, 0.004)); False gives the clean renderings of the same scene.
        supersample: pixels at object outlines and face edges are rendered from
            supersample x supersample subsamples, area-averaged (anti-aliasing).
        textures: ``"mixed"`` (the dataset's: rich, nearly uniform and repetitive textures)
            or ``"rich"``: the same geometry with multi-octave noise on every surface but the
            sky, and no window bands (a textured scene, for measuring matchers where texture
            is not what fails them).

    Returns:
        A dict of numpy arrays:
        ``left``, ``right``: H x W x 3 float32 RGB in [0, 1];
        ``disp_occ``: H x W float32 left-view disparity, exact at each pixel centre, > 0
        everywhere (the sky is 1000 m away);
        ``disp_noc``: the same, 0 where the left pixel's 3D point is not seen by the right
        camera: occluded by something nearer, or matching outside the right image's pixel
        grid (x - d < 0);
        ``disp_right``: H x W float32 right-view disparity (right x matches left x + d);
        ``obj_map``: H x W uint8, 0 = ground / buildings / sky, k >= 1 = object k;
        ``surface``: H x W uint8, 0 sky, 1 ground, 2 buildings, 3 object;
        ``lidar``: H x W float32 sparse disparity, 0 = no point;
        ``focal``, ``baseline``, ``horizon`` (image row of the horizon): floats.
    """
    height, width, supersample = int(height), int(width), int(supersample)
    if height <= 0 or width <= 0 or supersample <= 0:
        raise ValueError(f"height, width and supersample must be positive, got {height}, {width}, {supersample}")
    focal = default_focal(width) if focal is None else float(focal)
    baseline = float(baseline)
    if not focal > 0 or not baseline > 0:
        raise ValueError(f"focal and baseline must be positive, got {focal}, {baseline}")
    scene_seq, lidar_seq, photo_seq = np.random.SeedSequence(seed).spawn(3)
    scene = _sample_scene(np.random.default_rng(scene_seq), height, width, focal, baseline)
    if textures not in TEXTURES:
        raise ValueError(f"textures must be one of {', '.join(TEXTURES)}, got {textures!r}")
    if textures == "rich":
        _retexture(scene, np.random.default_rng(scene_seq.spawn(1)[0]))
    left_origin = np.zeros(3)
    right_origin = np.array([baseline, 0.0, 0.0])  # rotation about x keeps the x axis

    # rays through the pixel centres (the same directions for both rectified cameras)
    rays = _pixel_directions(scene, 1)
    depth, sid, face = _cast(scene, left_origin, rays)
    left = _render_view(scene, left_origin, rays, depth, sid, face, supersample)
    disp_occ = (focal * baseline / depth).reshape(height, width)
    depth_right, sid_right, face_right = _cast(scene, right_origin, rays)
    right = _render_view(scene, right_origin, rays, depth_right, sid_right, face_right, supersample)
    disp_right = (focal * baseline / depth_right).reshape(height, width)

    # visibility from the right camera: cast from it to each left point (t = 1 at the point)
    points = depth[:, None] * rays
    t_block, _, _ = _cast(scene, right_origin, points - right_origin)
    occluded = (t_block < 1.0 - 1e-6).reshape(height, width)
    x_right = np.arange(width)[None, :] - disp_occ
    disp_noc = np.where(occluded | (x_right < 0.0), 0.0, disp_occ)

    sid = sid.reshape(height, width)
    obj_map = np.zeros((height, width), np.uint8)
    is_object = sid >= _FIRST_OBJECT
    labels = np.array([o.label for o in scene.objects], np.uint8)
    if labels.size:
        obj_map[is_object] = labels[sid[is_object] - _FIRST_OBJECT]
    surface = np.minimum(sid, _FIRST_OBJECT).astype(np.uint8)

    lidar = _lidar(scene, np.random.default_rng(lidar_seq))

    if photometric:
        rng = np.random.default_rng(photo_seq)
        sigma = rng.uniform(0.001, 0.004)
        views = []
        for image in (left, right):
            gain, bias = rng.uniform(0.9, 1.1), rng.uniform(-0.03, 0.03)
            noisy = image * gain + bias + rng.normal(0.0, sigma, image.shape)
            views.append(np.clip(noisy, 0.0, 1.0).astype(np.float32))
        left, right = views

    return {
        "left": left,
        "right": right,
        "disp_occ": disp_occ.astype(np.float32),
        "disp_noc": disp_noc.astype(np.float32),
        "disp_right": disp_right.astype(np.float32),
        "obj_map": obj_map,
        "surface": surface,
        "lidar": lidar,
        "focal": focal,
        "baseline": baseline,
        "horizon": scene.horizon,
    }


# --------------------------------------------------------------------------------------
# The dataset on disk.


def frame_seed(seed: int, split: str, index: int) -> int:
    """The render seed of frame ``index`` of ``split``: a stable hash, so splits never share
    scenes and a frame's content does not depend on how many frames are written."""
    digest = hashlib.sha256(f"revlight-synth/{int(seed)}/{split}/{int(index)}".encode()).digest()
    return int.from_bytes(digest[:8], "little")


def frame_id(index: int) -> str:
    """KITTI-style sample id: ``000000_10``."""
    return f"{index:06d}_10"


def _params(n_train: int, n_test: int, seed: int, height: int, width: int,
            textures: str = "mixed") -> dict[str, Any]:
    if textures not in TEXTURES:
        raise ValueError(f"write_synth: textures must be one of {', '.join(TEXTURES)}, got {textures!r}")
    values = {"n_train": n_train, "n_test": n_test, "seed": seed, "height": height, "width": width}
    for key, value in values.items():
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise TypeError(f"write_synth: {key} must be an integer, got {value!r}")
    values = {k: int(v) for k, v in values.items()}
    if values["n_train"] < 0 or values["n_test"] < 0:
        raise ValueError(f"write_synth: frame counts must be >= 0, got {n_train}, {n_test}")
    if values["height"] <= 0 or values["width"] <= 0:
        raise ValueError(f"write_synth: height and width must be positive, got {height} x {width}")
    if textures != "mixed":  # the default's manifest is the same as before the option existed
        values["textures"] = textures
    return {"version": SYNTH_VERSION, **values}


def _read_json(path: Path) -> dict | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _manifest_params(data: dict | None) -> dict | None:
    if not data:
        return None
    params = data.get("params")
    return {"version": data.get("version"), **params} if isinstance(params, dict) else None


def synth_is_complete(root: str | os.PathLike, *, n_train: int = 400, n_test: int = 40, seed: int = 0,
                      height: int = 128, width: int = 384, textures: str = "mixed") -> bool:
    """Whether ``root`` holds a finished synthetic dataset with these parameters: its
    ``synth.json`` (written last) names them and this renderer version."""
    wanted = _params(n_train, n_test, seed, height, width, textures)
    return _manifest_params(_read_json(Path(root) / MANIFEST)) == wanted


def _frame_paths(split_dir: Path, sample: str) -> dict[str, Path]:
    return {folder: split_dir / folder / f"{sample}{suffix}" for folder, suffix in FRAME_FILES.items()}


def _write_frame(paths: dict[str, Path], frame: dict[str, Any]) -> None:
    write_image(paths["image_2"], frame["left"])
    write_image(paths["image_3"], frame["right"])
    write_disparity(paths["disp_occ_0"], frame["disp_occ"])
    write_disparity(paths["disp_noc_0"], frame["disp_noc"])
    write_image(paths["obj_map"], frame["obj_map"])
    write_png16(paths["lidar_0"], frame["lidar"])
    write_simple_calib(paths["calib"], frame["focal"], frame["baseline"])


_FRAME_NAME = re.compile(r"^(\d{6})_10\.(png|txt)$")


def _remove_stale(split_dir: Path, count: int) -> None:
    """Remove frames numbered ``count`` and above (left by a larger earlier dataset)."""
    for folder in FRAME_FILES:
        directory = split_dir / folder
        if not directory.is_dir():
            continue
        for path in directory.iterdir():
            match = _FRAME_NAME.match(path.name)
            if match and int(match.group(1)) >= count:
                path.unlink()


class _Progress:
    """tqdm when installed, else one carriage-return line on stderr with rate and ETA."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.enabled, self.done, self.start = total, enabled, 0, time.monotonic()
        self.bar = None
        if enabled:
            try:
                from tqdm import tqdm
            except ImportError:
                self.bar = None
            else:
                self.bar = tqdm(total=total, desc="synth", unit="frame", file=sys.stderr, dynamic_ncols=True)

    def update(self, note: str = "") -> None:
        self.done += 1
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.update(1)
            if note:
                self.bar.set_postfix_str(note, refresh=False)
            return
        elapsed = time.monotonic() - self.start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else 0.0
        end = "\n" if self.done == self.total else ""
        print(f"\rsynth {self.done}/{self.total} frames, {rate:.1f} frame/s, ETA {eta:.0f} s {note}",
              end=end, file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def write_synth(root: str | os.PathLike, n_train: int = 400, n_test: int = 40, seed: int = 0,
                height: int = 128, width: int = 384, overwrite: bool = False, progress: bool = True,
                textures: str = "mixed") -> Path:
    """Write the synthetic dataset under ``root`` in the KITTI 2015 layout.

    ``<root>/{training,testing}/`` each get ``image_2``, ``image_3`` (left, right PNG),
    ``disp_occ_0``, ``disp_noc_0``, ``lidar_0`` (16-bit PNG disparity x 256, 0 = invalid),
    ``obj_map`` (8-bit object index) and ``calib/<id>.txt`` (``focal: <px>`` and
    ``baseline: <m>``), ids ``000000_10``, ``000001_10``, ... Frame i of a split is
    ``render_frame(frame_seed(seed, split, i), height, width, textures=textures)``:
    ``textures="rich"`` gives the same scenes with every surface but the sky textured (a
    variant for measuring where texture is not what fails the matchers; write it to another
    root than the default dataset's, since a root holds one dataset).

    Every file is written atomically. A run can be resumed: ``synth.partial.json`` records the
    parameters of the run in progress, and a frame whose files all exist is skipped when the
    recorded parameters match (unless ``overwrite``). ``synth.json`` is written last; a root
    whose manifest matches the parameters is complete and is returned at once (unless
    ``overwrite``). Frames numbered beyond the requested counts are removed.

    Raises:
        DataError: ``root`` holds frame files but no manifest of this writer (another
            dataset, perhaps a real KITTI copy) and ``overwrite`` is False.
    """
    root = Path(root)
    wanted = _params(n_train, n_test, seed, height, width, textures)
    if not overwrite and synth_is_complete(root, n_train=n_train, n_test=n_test, seed=seed,
                                           height=height, width=width, textures=textures):
        return root
    manifest, partial = root / MANIFEST, root / PARTIAL
    previous = _manifest_params(_read_json(partial)) or _manifest_params(_read_json(manifest))
    ours = previous is not None
    foreign = any(next((root / split / "image_2").glob("*.png"), None) is not None for split in SPLITS)
    if not ours and not overwrite and foreign:
        raise DataError(root, "holds images but no synth.json or synth.partial.json, so it is not a dataset "
                              "written by write_synth; choose an empty folder or pass overwrite=True")
    resume = not overwrite and previous == wanted
    root.mkdir(parents=True, exist_ok=True)
    manifest.unlink(missing_ok=True)  # until every frame is there, the dataset is not complete
    atomic_write_text(partial, json.dumps({"version": SYNTH_VERSION, "params": _strip(wanted)}, indent=2) + "\n")

    counts = {"training": wanted["n_train"], "testing": wanted["n_test"]}
    bar = _Progress(sum(counts.values()), progress)
    rendered = 0
    try:
        for split, count in counts.items():
            split_dir = root / split
            for index in range(count):
                paths = _frame_paths(split_dir, frame_id(index))
                if resume and all(p.is_file() for p in paths.values()):
                    bar.update("skipped")
                    continue
                frame = render_frame(frame_seed(seed, split, index), height=height, width=width,
                                     textures=textures)
                _write_frame(paths, frame)
                rendered += 1
                bar.update()
            if ours:  # never delete frames of a root whose provenance is unknown
                _remove_stale(split_dir, count)
    finally:
        bar.close()
    focal = default_focal(wanted["width"])
    info = {
        "format": "revlight-synth",
        "version": SYNTH_VERSION,
        "params": _strip(wanted),
        "counts": counts,
        "focal": focal,
        "baseline": DEFAULT_BASELINE,
        "layout": {folder: f"<split>/{folder}/<id>{suffix}" for folder, suffix in FRAME_FILES.items()},
    }
    atomic_write_text(manifest, json.dumps(info, indent=2) + "\n")
    partial.unlink(missing_ok=True)
    return root


def _strip(params: dict) -> dict:
    return {k: v for k, v in params.items() if k != "version"}


def ensure_synth(root: str | os.PathLike, *, n_train: int = 400, n_test: int = 40, seed: int = 0,
                 height: int = 128, width: int = 384, progress: bool = True,
                 textures: str = "mixed") -> Path:
    """Return ``root``, generating (or finishing) the dataset first unless it is complete
    with these parameters.

    Raises:
        DataError: ``root`` holds a finished dataset of this renderer with other parameters
            (a task does not re-render someone's dataset: ``task=synth`` with the same
            settings does, or another ``data.root`` keeps both).
    """
    params = dict(n_train=n_train, n_test=n_test, seed=seed, height=height, width=width,
                  textures=textures)
    if synth_is_complete(root, **params):
        return Path(root)
    held = _manifest_params(_read_json(Path(root) / MANIFEST))
    wanted = _params(**params)
    if held is not None and held.get("version") == wanted.get("version"):
        differ = [k for k in wanted if k != "version" and held.get(k) != wanted[k]]
        has = ", ".join(f"{k}={held.get(k)}" for k in differ)
        asked = " ".join(f"data.{k}={wanted[k]}" for k in differ)
        raise DataError(root, f"holds the synthetic dataset with {has}, not the asked {asked}: "
                              "a task does not render it again; set another data.root (or "
                              "re-render this one: python -m revlight task=synth with the same "
                              "settings)")
    return write_synth(root, progress=progress, **params)
