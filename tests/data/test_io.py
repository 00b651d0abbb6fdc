"""Data IO: 16-bit PNG, PFM, calibration, velodyne, depth, atomic writes (revlight/data/io.py).

Every file a test reads is built here, most of them byte by byte, so the tests check the
formats themselves and not only that the writers and readers agree with each other.
"""

from __future__ import annotations

import os
import struct

import cv2
import numpy as np
import pytest

from revlight.data import io
from revlight.data.io import DataError


def _leftovers(folder) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


# -- 16-bit PNG --------------------------------------------------------------------------------

def test_png16_round_trip_within_half_a_step(tmp_path):
    rng = np.random.default_rng(0)
    disparity = rng.uniform(0.5, 200.0, size=(7, 11)).astype(np.float32)
    path = io.write_disparity(tmp_path / "d.png", disparity)
    back = io.read_disparity(path)
    assert back.dtype == np.float32 and back.shape == (7, 11)
    assert np.abs(back - disparity).max() <= 1 / 512 + 1e-6


def test_png16_invalid_stays_zero(tmp_path):
    disparity = np.array([[0.0, -3.0, np.nan], [np.inf, 12.5, 0.001]], dtype=np.float32)
    back = io.read_disparity(io.write_disparity(tmp_path / "d.png", disparity))
    np.testing.assert_array_equal(back[0], 0.0)
    assert back[1, 0] == 0.0 and back[1, 1] == 12.5
    assert back[1, 2] == pytest.approx(1 / 256)  # tiny positive values stay valid, not 0


def test_png16_clipping_is_counted_and_named(tmp_path, caplog):
    disparity = np.array([[10.0, 255.99, 300.0, 1000.0]], dtype=np.float32)
    with caplog.at_level("WARNING", logger="revlight"):
        back = io.read_disparity(io.write_disparity(tmp_path / "d.png", disparity))
    np.testing.assert_allclose(back, [[10.0, 255.99, 65535 / 256, 65535 / 256]], atol=1 / 512)
    (record,) = [r for r in caplog.records if "clipped" in r.getMessage()]
    assert "d.png: 2 value(s) above 255.996 clipped" in record.getMessage()
    assert "largest 1000.00" in record.getMessage()
    caplog.clear()
    with caplog.at_level("WARNING", logger="revlight"):
        io.write_disparity(tmp_path / "ok.png", np.full((2, 2), 255.99, np.float32))
    assert not caplog.records  # nothing clipped, nothing said


def test_disparity_pfm_keeps_any_value_and_marks_none_with_inf(tmp_path):
    disparity = np.array([[0.0, 12.5, 300.0], [-1.0, np.nan, 1000.25]], dtype=np.float32)
    path = io.write_disparity(tmp_path / "d.pfm", disparity)
    raw = io.read_pfm(path)
    assert np.isinf(raw[0, 0]) and np.isinf(raw[1, 0]) and np.isinf(raw[1, 1])
    np.testing.assert_array_equal(io.read_disparity(path),
                                  [[0.0, 12.5, 300.0], [0.0, 0.0, 1000.25]])


def test_png16_errors_name_the_file(tmp_path):
    corrupt = tmp_path / "corrupt.png"
    corrupt.write_bytes(b"\x89PNG\r\n\x1a\n" + b"garbage" * 10)
    with pytest.raises(DataError, match="corrupt") as error:
        io.read_disparity(corrupt)
    assert str(corrupt) in str(error.value)

    rgb = tmp_path / "rgb.png"
    cv2.imwrite(str(rgb), np.zeros((4, 5, 3), np.uint8))
    with pytest.raises(DataError, match="16-bit") as error:
        io.read_disparity(rgb)
    assert str(rgb) in str(error.value) and "uint8" in str(error.value)

    missing = tmp_path / "nope" / "missing.png"
    with pytest.raises(DataError, match="no such file") as error:
        io.read_disparity(missing)
    assert str(missing) in str(error.value)


# -- PFM ---------------------------------------------------------------------------------------

def _pfm_bytes(magic: bytes, width: int, height: int, scale: bytes, values, dtype: str) -> bytes:
    return magic + b"\n" + f"{width} {height}".encode() + b"\n" + scale + b"\n" + \
        np.asarray(values, dtype=dtype).tobytes()


@pytest.mark.parametrize("little_endian", [True, False])
def test_pfm_round_trip_grey_and_colour(tmp_path, little_endian):
    rng = np.random.default_rng(1)
    grey = rng.normal(size=(5, 7)).astype(np.float32)
    colour = rng.normal(size=(4, 3, 3)).astype(np.float32)
    grey[0, 0], grey[4, 6], colour[1, 2, 0] = np.inf, np.nan, -np.inf
    for name, array in (("grey", grey), ("colour", colour)):
        path = io.write_pfm(tmp_path / f"{name}.pfm", array, little_endian=little_endian)
        back = io.read_pfm(path)
        assert back.dtype == np.float32 and back.shape == array.shape
        assert back.dtype.byteorder in ("=", "|")  # native, whatever the file held
        np.testing.assert_array_equal(back, array)  # equal_nan is the default
    header = (tmp_path / "grey.pfm").read_bytes().split(b"\n")[:3]
    assert header[0] == b"Pf" and header[1] == b"7 5"
    assert float(header[2]) == (-1.0 if little_endian else 1.0)
    assert (tmp_path / "colour.pfm").read_bytes().startswith(b"PF\n3 4\n")


def test_pfm_rows_are_stored_bottom_to_top(tmp_path):
    # A 2-row, 3-column grey file written by hand: the first stored row is the image's bottom.
    path = tmp_path / "rows.pfm"
    path.write_bytes(b"Pf\n3 2\n-1.0\n" + struct.pack("<6f", 1, 2, 3, 4, 5, 6))
    np.testing.assert_array_equal(io.read_pfm(path), [[4, 5, 6], [1, 2, 3]])
    # and the writer stores them the same way
    io.write_pfm(tmp_path / "back.pfm", np.array([[4, 5, 6], [1, 2, 3]], np.float32))
    assert (tmp_path / "back.pfm").read_bytes() == b"Pf\n3 2\n-1.0\n" + struct.pack("<6f", 1, 2, 3, 4, 5, 6)


def test_pfm_big_endian_written_by_hand(tmp_path):
    grey = tmp_path / "big.pfm"
    grey.write_bytes(b"Pf\n2 2\n1.000000\n" + struct.pack(">4f", 1.5, -2.0, np.inf, 8.0))
    np.testing.assert_array_equal(io.read_pfm(grey), [[np.inf, 8.0], [1.5, -2.0]])

    # colour: pixels interleaved R, G, B; 1 x 2 image, scale magnitude other than 1
    colour = tmp_path / "big_colour.pfm"
    colour.write_bytes(b"PF\n2 1\n0.5\n" + struct.pack(">6f", 1, 2, 3, 4, 5, 6))
    back = io.read_pfm(colour)
    assert back.shape == (1, 2, 3)
    np.testing.assert_array_equal(back[0], [[1, 2, 3], [4, 5, 6]])


def test_pfm_little_endian_written_by_hand(tmp_path):
    path = tmp_path / "little.pfm"
    path.write_bytes(_pfm_bytes(b"Pf", 3, 1, b"-1", [0.25, np.inf, -7.0], "<f4"))
    np.testing.assert_array_equal(io.read_pfm(path), [[0.25, np.inf, -7.0]])


def test_pfm_header_on_one_line_and_trailing_bytes(tmp_path):
    path = tmp_path / "one_line.pfm"
    path.write_bytes(b"Pf 2 1 -1\n" + struct.pack("<2f", 3.0, 4.0) + b"\n")
    np.testing.assert_array_equal(io.read_pfm(path), [[3.0, 4.0]])


def test_pfm_truncated(tmp_path):
    path = tmp_path / "short.pfm"
    path.write_bytes(b"Pf\n3 2\n-1.0\n" + struct.pack("<5f", 1, 2, 3, 4, 5))
    with pytest.raises(DataError) as error:
        io.read_pfm(path)
    assert str(path) in str(error.value)
    assert "truncated: expected 24 bytes of pixel data, found 20" in str(error.value)


@pytest.mark.parametrize(
    "content, message",
    [
        (b"P6\n3 2\n255\n" + bytes(18), "not a PFM file"),
        (b"\x89PNG\r\n\x1a\n", "not a PFM file"),
        (b"", "bad PFM header"),
        (b"Pf\nthree 2\n-1\n" + bytes(24), "bad PFM header"),
        (b"Pf\n3 0\n-1\n", "bad PFM header"),
        (b"Pf\n3 2\n0\n" + bytes(24), "bad PFM header"),
        (b"Pf\n3 2", "bad PFM header"),
    ],
)
def test_pfm_bad_header(tmp_path, content, message):
    path = tmp_path / "bad.pfm"
    path.write_bytes(content)
    with pytest.raises(DataError, match=message) as error:
        io.read_pfm(path)
    assert str(path) in str(error.value)


def test_pfm_missing_file(tmp_path):
    with pytest.raises(DataError, match="no such file") as error:
        io.read_pfm(tmp_path / "gone.pfm")
    assert "gone.pfm" in str(error.value)


def test_write_pfm_rejects_bad_shapes(tmp_path):
    for shape in [(4,), (2, 2, 2), (2, 2, 4), (0, 3)]:
        with pytest.raises(DataError, match="H x W"):
            io.write_pfm(tmp_path / "x.pfm", np.zeros(shape, np.float32))
    assert not (tmp_path / "x.pfm").exists()
    io.write_pfm(tmp_path / "one.pfm", np.ones((2, 3, 1)))  # H x W x 1 is grey
    assert io.read_pfm(tmp_path / "one.pfm").shape == (2, 3)


def test_read_disparity_pfm_maps_inf_to_invalid(tmp_path):
    path = tmp_path / "disp0GT.pfm"
    path.write_bytes(b"Pf\n3 1\n-1\n" + struct.pack("<3f", np.inf, 12.25, np.nan))
    disparity = io.read_disparity(path)
    assert disparity.dtype == np.float32
    np.testing.assert_array_equal(disparity, [[0.0, 12.25, 0.0]])

    colour = io.write_pfm(tmp_path / "colour.pfm", np.ones((2, 2, 3)))
    with pytest.raises(DataError, match="grey") as error:
        io.read_disparity(colour)
    assert str(colour) in str(error.value)


# -- calibration -------------------------------------------------------------------------------

P_RECT_02 = ("7.215377e+02 0.000000e+00 6.095593e+02 4.485728e+01 0.000000e+00 7.215377e+02 "
             "1.728540e+02 2.163791e-01 0.000000e+00 0.000000e+00 1.000000e+00 2.745884e-03")
P_RECT_03 = ("7.215377e+02 0.000000e+00 6.095593e+02 -3.395242e+02 0.000000e+00 7.215377e+02 "
             "1.728540e+02 2.199936e+00 0.000000e+00 0.000000e+00 1.000000e+00 2.729905e-03")
CAM_TO_CAM = f"""calib_time: 09-Jan-2012 13:57:47
corner_dist: 9.950000e-02
S_00: 1.392000e+03 5.120000e+02
K_00: 9.842439e+02 0.000000e+00 6.900000e+02 0.000000e+00 9.808141e+02 2.331966e+02 0.000000e+00 0.000000e+00 1.000000e+00
D_00: -3.728755e-01 2.037299e-01 2.219027e-03 1.383707e-03 -7.233722e-02
R_00: 1.000000e+00 0.000000e+00 0.000000e+00 0.000000e+00 1.000000e+00 0.000000e+00 0.000000e+00 0.000000e+00 1.000000e+00
T_00: 2.573699e-16 -1.059758e-16 1.614870e-16
S_rect_00: 1.242000e+03 3.750000e+02
R_rect_00: 9.999239e-01 9.837760e-03 -7.445048e-03 -9.869795e-03 9.999421e-01 -4.278459e-03 7.402527e-03 4.351614e-03 9.999631e-01
P_rect_00: 7.215377e+02 0.000000e+00 6.095593e+02 0.000000e+00 0.000000e+00 7.215377e+02 1.728540e+02 0.000000e+00 0.000000e+00 0.000000e+00 1.000000e+00 0.000000e+00
S_rect_02: 1.242000e+03 3.750000e+02
R_rect_02: 9.998817e-01 1.511453e-02 -2.841595e-03 -1.511724e-02 9.998853e-01 -9.338510e-04 2.827154e-03 9.766976e-04 9.999955e-01
P_rect_02: {P_RECT_02}
S_rect_03: 1.242000e+03 3.750000e+02
P_rect_03: {P_RECT_03}
"""
VELO_TO_CAM = """calib_time: 15-Mar-2012 11:37:16
R: 7.533745e-03 -9.999714e-01 -6.166020e-04 1.480249e-02 7.280733e-04 -9.998902e-01 9.998621e-01 7.523790e-03 1.480755e-02
T: -4.069766e-03 -7.631618e-02 -2.717806e-01
delta_f: 0.000000e+00 0.000000e+00
delta_c: 0.000000e+00 0.000000e+00
"""
KITTI_BASELINE = (44.85728 + 339.5242) / 721.5377  # 0.53273 m


def test_kitti_cam_to_cam(tmp_path):
    path = tmp_path / "calib_cam_to_cam.txt"
    path.write_text(CAM_TO_CAM)
    calib = io.read_kitti_calib(path)
    assert "calib_time" not in calib
    assert calib["corner_dist"].tolist() == [0.0995]
    assert calib["P_rect_02"].shape == (12,) and calib["R_rect_00"].shape == (9,)
    assert calib["P_rect_03"][3] == pytest.approx(-339.5242)
    focal, baseline = io.kitti_focal_baseline(calib)
    assert focal == pytest.approx(721.5377)
    assert baseline == pytest.approx(0.5327, abs=1e-3)
    assert baseline == pytest.approx(KITTI_BASELINE)
    assert io.read_focal_baseline(path) == pytest.approx((721.5377, KITTI_BASELINE))


def test_kitti_object_style_calib(tmp_path):
    # KITTI 2012/2015 per-frame files (object/odometry style): P0..P3 without the _rect_ names.
    path = tmp_path / "000000.txt"
    path.write_text(f"P0: {P_RECT_02}\nP1: {P_RECT_03}\nP2: {P_RECT_02}\nP3: {P_RECT_03}\n"
                    "R0_rect: 1 0 0 0 1 0 0 0 1\n\n")
    calib = io.read_kitti_calib(path)
    assert sorted(calib) == ["P0", "P1", "P2", "P3", "R0_rect"]
    assert io.kitti_focal_baseline(calib) == pytest.approx((721.5377, KITTI_BASELINE))
    assert io.read_focal_baseline(path) == pytest.approx((721.5377, KITTI_BASELINE))


def test_kitti_calib_errors(tmp_path):
    with pytest.raises(ValueError, match=r"P_rect_03 \(or P3\).*found keys: P_rect_02"):
        io.kitti_focal_baseline({"P_rect_02": np.zeros(12) + 1})
    with pytest.raises(ValueError, match="P_rect_02 .* and P_rect_03"):
        io.kitti_focal_baseline({})
    with pytest.raises(ValueError, match="12"):
        io.kitti_focal_baseline({"P2": np.ones(9), "P3": np.ones(12)})

    velo = tmp_path / "calib_velo_to_cam.txt"
    velo.write_text(VELO_TO_CAM)
    with pytest.raises(DataError, match="P_rect_02") as error:
        io.read_focal_baseline(velo)
    assert str(velo) in str(error.value)

    notes = tmp_path / "notes.txt"
    notes.write_text("calib_time: 09-Jan-2012 13:57:47\nhello\n")
    with pytest.raises(DataError, match="key: number") as error:
        io.read_kitti_calib(notes)
    assert str(notes) in str(error.value)
    with pytest.raises(DataError, match="no such file"):
        io.read_kitti_calib(tmp_path / "missing.txt")


MIDDLEBURY = """cam0=[3997.684 0 1176.728; 0 3997.684 1011.728; 0 0 1]
cam1=[3997.684 0 1307.839; 0 3997.684 1011.728; 0 0 1]
doffs=131.111
baseline=193.001
width=2964
height=1988
ndisp=280
isint=0
vmin=31
vmax=257
dyavg=0.918
dymax=1.516
"""


def test_middlebury_calib(tmp_path):
    path = tmp_path / "calib.txt"
    path.write_text(MIDDLEBURY.replace("\n", "\r\n"))  # Windows line ends are common there
    calib = io.read_middlebury_calib(path)
    assert calib["cam0"].shape == (3, 3) and calib["cam1"][0, 2] == pytest.approx(1307.839)
    np.testing.assert_allclose(calib["cam0"][2], [0, 0, 1])
    assert calib["doffs"] == pytest.approx(131.111) and isinstance(calib["width"], float)
    assert (calib["width"], calib["height"], calib["ndisp"]) == (2964, 1988, 280)
    assert calib["baseline"] == pytest.approx(193.001)  # as in the file: mm
    assert calib["focal"] == pytest.approx(3997.684)
    assert calib["baseline_m"] == pytest.approx(0.193001)
    assert io.read_focal_baseline(path) == pytest.approx((3997.684, 0.193001))


def test_middlebury_calib_errors(tmp_path):
    path = tmp_path / "calib.txt"
    path.write_text("cam0=[1 0 2; 0 1 3]\nbaseline=10\n")
    with pytest.raises(DataError, match="3 x 3") as error:
        io.read_middlebury_calib(path)
    assert str(path) in str(error.value)
    path.write_text("cam0=[1 0 2; 0 1 3; 0 0 1]\ndoffs=0\n")
    with pytest.raises(DataError, match="no baseline"):
        io.read_middlebury_calib(path)


def test_simple_calib_round_trip(tmp_path):
    path = io.write_simple_calib(tmp_path / "calib" / "000003.txt", 0.1 + 0.2, 1 / 3)
    assert path.read_text() == f"focal: {0.1 + 0.2!r}\nbaseline: {1 / 3!r}\n"
    assert io.read_focal_baseline(path) == (0.1 + 0.2, 1 / 3)  # exact
    assert _leftovers(path.parent) == []
    for focal, baseline in [(0.0, 0.5), (700.0, -0.5), (np.nan, 0.5)]:
        with pytest.raises(DataError, match="positive"):
            io.write_simple_calib(tmp_path / "bad.txt", focal, baseline)
    assert not (tmp_path / "bad.txt").exists()


def test_read_focal_baseline_unknown_format(tmp_path):
    path = tmp_path / "calib.txt"
    path.write_text("focal: 700\n")
    with pytest.raises(DataError, match="unknown calibration format") as error:
        io.read_focal_baseline(path)
    assert str(path) in str(error.value)


# -- velodyne ----------------------------------------------------------------------------------

# velodyne: x forward, y left, z up; camera: x right, y down, z forward
VELO_AXES_TO_CAM = np.array([[0, -1, 0], [0, 0, -1], [1, 0, 0]], dtype=np.float64)
FOCAL, BASELINE, CX, CY, HEIGHT, WIDTH = 100.0, 0.5, 20.0, 10.0, 24, 40


def _flat(matrix) -> str:
    return " ".join(f"{v:.9e}" for v in np.ravel(matrix))


def _synthetic_calib(tmp_path):
    velo = tmp_path / "calib_velo_to_cam.txt"
    velo.write_text(f"calib_time: 15-Mar-2012 11:37:16\nR: {_flat(VELO_AXES_TO_CAM)}\nT: 0 0 0\n")
    k = np.array([[FOCAL, 0, CX], [0, FOCAL, CY], [0, 0, 1]])
    p2 = np.hstack([k, np.zeros((3, 1))])
    p3 = np.hstack([k, [[-FOCAL * BASELINE], [0], [0]]])
    cam = tmp_path / "calib_cam_to_cam.txt"
    cam.write_text(f"R_rect_00: {_flat(np.eye(3))}\nP_rect_02: {_flat(p2)}\nP_rect_03: {_flat(p3)}\n")
    return io.read_kitti_calib(velo), io.read_kitti_calib(cam)


def test_velodyne_read(tmp_path):
    points = np.array([[1, 2, 3, 0.5], [-4, 5.5, 6, 1.0]], dtype=np.float32)
    path = tmp_path / "0000000000.bin"
    path.write_bytes(points.astype("<f4").tobytes())
    back = io.read_velodyne(path)
    assert back.dtype == np.float32 and back.shape == (2, 4)
    np.testing.assert_array_equal(back, points)

    path.write_bytes(points.astype("<f4").tobytes()[:-4])
    with pytest.raises(DataError, match="multiple of 16") as error:
        io.read_velodyne(path)
    assert str(path) in str(error.value)
    with pytest.raises(DataError, match="no such file"):
        io.read_velodyne(tmp_path / "none.bin")


def test_velodyne_projection_lands_where_expected(tmp_path):
    velo_calib, cam_calib = _synthetic_calib(tmp_path)
    points = np.array(
        [
            [10.0, 0.0, 0.0, 0.1],    # straight ahead -> principal point (20, 10), depth 10
            [20.0, 0.0, 0.0, 0.2],    # same pixel, farther: hidden by the one above
            [20.0, -2.0, 1.0, 0.3],   # 2 m right, 1 m up, 20 m ahead -> u = 30, v = 5
            [5.0, 0.5, -0.4, 0.4],    # 0.5 m left, 0.4 m down, 5 m -> u = 10, v = 18
            [-10.0, 1.0, 1.0, 0.5],   # behind: would project to (30, 20) if kept
            [1.0, -50.0, 0.0, 0.6],   # ahead but far outside the image
            [0.0, 1.0, 1.0, 0.7],     # in the camera plane (depth 0)
        ],
        dtype=np.float32,
    )
    path = tmp_path / "scan.bin"
    points.astype("<f4").tofile(path)
    depth, disparity = io.project_velodyne(io.read_velodyne(path), velo_calib, cam_calib, HEIGHT, WIDTH)
    assert depth.shape == disparity.shape == (HEIGHT, WIDTH)
    assert depth.dtype == disparity.dtype == np.float32

    expected = {(10, 20): 10.0, (5, 30): 20.0, (18, 10): 5.0}
    hit = {tuple(rc): float(depth[tuple(rc)]) for rc in np.argwhere(depth > 0)}
    assert hit == pytest.approx(expected)
    assert depth[20, 30] == 0.0  # the point behind the camera is dropped
    for (row, col), z in expected.items():
        assert disparity[row, col] == pytest.approx(FOCAL * BASELINE / z)
    assert np.array_equal(disparity > 0, depth > 0)


def test_velodyne_nearest_wins_whatever_the_order(tmp_path):
    velo_calib, cam_calib = _synthetic_calib(tmp_path)
    far, near = [30.0, 0.0, 0.0, 0.0], [12.0, 0.0, 0.0, 0.0]
    for points in ([far, near, far], [near, far], [far, far, near]):
        depth, disparity = io.project_velodyne(np.array(points, np.float32), velo_calib, cam_calib,
                                               HEIGHT, WIDTH)
        assert depth[10, 20] == pytest.approx(12.0)
        assert disparity[10, 20] == pytest.approx(FOCAL * BASELINE / 12.0)
        assert np.count_nonzero(depth) == 1


def test_velodyne_projection_matches_a_point_by_point_reference(tmp_path):
    # Real KITTI calibration (rotation, translation, rectification), checked against the
    # devkit's chain written out one point at a time.
    (tmp_path / "calib_velo_to_cam.txt").write_text(VELO_TO_CAM)
    (tmp_path / "calib_cam_to_cam.txt").write_text(CAM_TO_CAM)
    velo_calib = io.read_kitti_calib(tmp_path / "calib_velo_to_cam.txt")
    cam_calib = io.read_kitti_calib(tmp_path / "calib_cam_to_cam.txt")
    height, width = 375, 1242
    rng = np.random.default_rng(3)
    points = np.column_stack([rng.uniform(-20, 60, 3000), rng.uniform(-30, 30, 3000),
                              rng.uniform(-3, 2, 3000), rng.uniform(0, 1, 3000)]).astype(np.float32)
    points[1::7, :3] = points[::7, :3][: len(points[1::7])] * 1.5  # many shared pixels

    tr = np.eye(4)
    tr[:3, :3], tr[:3, 3] = velo_calib["R"].reshape(3, 3), velo_calib["T"]
    rect = np.eye(4)
    rect[:3, :3] = cam_calib["R_rect_00"].reshape(3, 3)
    p2 = cam_calib["P_rect_02"].reshape(3, 4)
    reference: dict[tuple[int, int], float] = {}
    for x, y, z, _ in points.astype(np.float64):
        cam = p2 @ rect @ tr @ np.array([x, y, z, 1.0])
        if x <= 0 or cam[2] <= 0:
            continue
        col, row = int(np.floor(cam[0] / cam[2] + 0.5)), int(np.floor(cam[1] / cam[2] + 0.5))
        if 0 <= col < width and 0 <= row < height:
            reference[row, col] = min(cam[2], reference.get((row, col), np.inf))
    assert len(reference) > 300

    depth, disparity = io.project_velodyne(points, velo_calib, cam_calib, height, width)
    hit = {tuple(rc): float(depth[tuple(rc)]) for rc in np.argwhere(depth > 0)}
    assert hit.keys() == reference.keys()
    np.testing.assert_allclose([hit[k] for k in reference], list(reference.values()), rtol=1e-6)
    focal, baseline = io.kitti_focal_baseline(cam_calib)
    np.testing.assert_allclose(disparity[depth > 0], focal * baseline / depth[depth > 0], rtol=1e-6)


def test_velodyne_projection_errors(tmp_path):
    velo_calib, cam_calib = _synthetic_calib(tmp_path)
    points = np.zeros((3, 4), np.float32)
    with pytest.raises(ValueError, match="R and T"):
        io.project_velodyne(points, {"T": np.zeros(3)}, cam_calib, HEIGHT, WIDTH)
    with pytest.raises(ValueError, match="R_rect_00"):
        io.project_velodyne(points, velo_calib, {"P_rect_02": cam_calib["P_rect_02"]}, HEIGHT, WIDTH)
    with pytest.raises(ValueError, match="N x 4"):
        io.project_velodyne(np.zeros((3, 5)), velo_calib, cam_calib, HEIGHT, WIDTH)
    depth, disparity = io.project_velodyne(np.zeros((0, 4)), velo_calib, cam_calib, HEIGHT, WIDTH)
    assert not depth.any() and not disparity.any()


# -- depth -------------------------------------------------------------------------------------

def test_depth_png_round_trip(tmp_path):
    depth = np.array([[0.0, 1.0, 79.996], [12.3456, np.nan, 255.0]], dtype=np.float32)
    path = io.write_depth_png(tmp_path / "depth" / "0000000005.png", depth)
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert raw.dtype == np.uint16 and raw[0, 1] == 256
    back = io.read_depth_png(path)
    assert back.dtype == np.float32
    assert back[0, 0] == 0 and back[1, 1] == 0
    valid = np.isfinite(depth) & (depth > 0)
    assert np.abs(back[valid] - depth[valid]).max() <= 1 / 512 + 1e-5

    rgb = tmp_path / "rgb.png"
    cv2.imwrite(str(rgb), np.zeros((2, 2, 3), np.uint8))
    with pytest.raises(DataError, match="depth") as error:
        io.read_depth_png(rgb)
    assert str(rgb) in str(error.value)


def test_disparity_depth_conversions():
    disparity = np.array([[0.0, 10.0, 0.5], [np.nan, np.inf, -2.0]], dtype=np.float32)
    depth = io.disparity_to_depth(disparity, focal=100.0, baseline=0.5)
    assert depth.dtype == np.float32
    np.testing.assert_allclose(depth, [[0.0, 5.0, 80.0], [0.0, 0.0, 0.0]])  # 100 m -> capped
    assert io.disparity_to_depth(disparity, 100.0, 0.5, max_depth=None)[0, 2] == pytest.approx(100.0)

    back = io.depth_to_disparity(np.array([0.0, 5.0, 80.0, np.nan, -1.0]), 100.0, 0.5)
    assert back.dtype == np.float32
    np.testing.assert_allclose(back, [0.0, 10.0, 0.625, 0.0, 0.0])

    rng = np.random.default_rng(4)
    d = rng.uniform(1.0, 100.0, (5, 6)).astype(np.float32)
    np.testing.assert_allclose(io.depth_to_disparity(io.disparity_to_depth(d, 720.0, 0.54), 720.0, 0.54),
                               d, rtol=1e-5)


# -- atomic writes -----------------------------------------------------------------------------

def test_atomic_writes_leave_no_temp_files(tmp_path):
    io.write_disparity(tmp_path / "a.png", np.ones((3, 3)))
    io.write_pfm(tmp_path / "a.pfm", np.ones((3, 3)))
    io.write_depth_png(tmp_path / "b.png", np.ones((3, 3)))
    io.write_simple_calib(tmp_path / "c.txt", 700.0, 0.5)
    io.write_disparity(tmp_path / "a.png", np.full((3, 3), 2.0))  # overwrite in place
    assert _leftovers(tmp_path) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.pfm", "a.png", "b.png", "c.txt"]
    assert io.read_disparity(tmp_path / "a.png")[0, 0] == 2.0


def test_failed_encoding_keeps_the_target(tmp_path):
    target = tmp_path / "d.png"
    io.write_disparity(target, np.full((2, 2), 3.0))
    before = target.read_bytes()
    with pytest.raises(DataError, match="H x W") as error:
        io.write_disparity(target, np.ones((2, 2, 3)))
    assert str(target) in str(error.value)
    pfm = io.write_pfm(tmp_path / "d.pfm", np.ones((2, 2)))
    pfm_before = pfm.read_bytes()
    with pytest.raises(DataError):
        io.write_pfm(pfm, np.ones((2, 2, 2)))
    assert target.read_bytes() == before and pfm.read_bytes() == pfm_before
    assert _leftovers(tmp_path) == []


def test_failed_rename_cleans_up_and_keeps_the_target(tmp_path, monkeypatch):
    target = io.write_pfm(tmp_path / "d.pfm", np.ones((2, 2)))
    before = target.read_bytes()

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(io.DataError, match=r"d.pfm: could not be written \(disk full\); what "
                                           r"was there before is kept"):
        io.write_pfm(target, np.zeros((4, 4)))
    assert target.read_bytes() == before
    assert _leftovers(tmp_path) == []


def test_atomic_writes_get_the_usual_file_mode(tmp_path):
    import stat

    mask = os.umask(0o022)
    os.umask(mask)
    path = io.atomic_write_text(tmp_path / "a.txt", "x")
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o666 & ~mask
