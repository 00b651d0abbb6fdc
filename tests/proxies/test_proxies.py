"""task=proxies end to end on the synthetic dataset, the proxy sources, resuming."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

import revlight
from revlight.app import run
from revlight.data import io


@pytest.fixture(scope="module")
def synth_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("synth")
    from revlight.data.synth import write_synth

    write_synth(root, n_train=3, n_test=2, height=64, width=192, progress=False)
    return root


def proxies_cfg(root, out, *extra):
    return revlight.compose([
        "task=proxies", f"data.root={root}", "data.n_train=3", "data.n_test=2",
        "data.height=64", "data.width=192", f"output_dir={out}", *extra])


@pytest.mark.parametrize(("matcher", "filter_"), [("bm", "wild"), ("sgm", "lrc")])
def test_traditional_proxies_with_table1_statistics(synth_root, tmp_path, matcher, filter_,
                                                    capsys):
    out = tmp_path / "out"
    results = run(proxies_cfg(synth_root, out, f"matcher={matcher}", "matcher.max_disp=64",
                              f"filter={filter_}"))
    files = sorted((out / "proxies").glob("*.png"))
    assert [f.stem for f in files] == ["000000_10", "000001_10", "000002_10"]
    written = json.loads((out / "metrics.json").read_text())
    assert set(written) == {"protocol", "all", "noc"} and written["protocol"] == "proxy"
    for region in ("all", "noc"):
        assert written[region] == pytest.approx(results[region], nan_ok=True)
    # The statistics are those of the files against the ground truth.
    densities = []
    for f in files:
        proxy = io.read_disparity(f)
        densities.append(100 * (proxy > 0).mean())
    assert results["all"]["density"] == pytest.approx(np.mean(densities), abs=1e-3)
    assert 0 < results["noc"]["density"] < 100
    assert results["noc"]["d1"] < 10  # filtered proxies are reliable
    assert "density" in capsys.readouterr().out


def test_resume_keeps_outputs_and_overwrite_recomputes(synth_root, tmp_path):
    out = tmp_path / "out"
    cfg = proxies_cfg(synth_root, out, "matcher=bm", "matcher.max_disp=64", "filter=lrc")
    first = run(cfg)
    target = out / "proxies" / "000001_10.png"
    io.write_disparity(target, np.full((64, 192), 7.0, np.float32))  # a marked file
    (out / "proxies" / "000002_10.png").unlink()  # as if interrupted before this frame
    second = run(cfg)
    assert (io.read_disparity(target) == 7.0).all()  # kept, not recomputed
    assert (out / "proxies" / "000002_10.png").is_file()
    assert second["all"]["density"] != first["all"]["density"]  # read back the marked file
    run(proxies_cfg(synth_root, out, "matcher=bm", "matcher.max_disp=64", "filter=lrc",
                    "task.overwrite=true"))
    assert not (io.read_disparity(target) == 7.0).all()


def test_a_resumed_run_reports_the_figures_of_the_fresh_one(synth_root, tmp_path):
    """The statistics are those of the stored files (1/256 px steps), computed or kept."""
    cfg = proxies_cfg(synth_root, tmp_path / "out", "matcher=sgm", "matcher.max_disp=64",
                      "filter=lrc")
    fresh = run(cfg)
    kept = run(cfg)  # every file is there: nothing is recomputed
    assert kept == fresh


def test_right_view_proxies(synth_root, tmp_path):
    out = tmp_path / "out"
    run(proxies_cfg(synth_root, out, "matcher=bm", "matcher.max_disp=64", "filter=lrc",
                    "task.right=true"))
    right = io.read_disparity(out / "proxies_right" / "000000_10.png")
    left = io.read_disparity(out / "proxies" / "000000_10.png")
    assert right.shape == left.shape and (right > 0).mean() > 0.2
    # A right-view proxy at x matches the left view at x + d: most agree within 1 px.
    ys, xs = np.nonzero(right)
    xl = np.round(xs + right[ys, xs]).astype(int)
    inside = xl < right.shape[1]
    both = left[ys[inside], xl[inside]] > 0
    agree = np.abs(left[ys[inside], xl[inside]][both] - right[ys, xs][inside][both]) <= 1
    assert agree.mean() > 0.9


def test_lidar_and_gt_sources(synth_root, tmp_path):
    lidar = io.read_disparity(synth_root / "training" / "lidar_0" / "000000_10.png")
    raw = run(proxies_cfg(synth_root, tmp_path / "raw", "proxy=lidar"))
    np.testing.assert_array_equal(io.read_disparity(tmp_path / "raw" / "proxies" /
                                                    "000000_10.png"), lidar)
    filtered = run(proxies_cfg(synth_root, tmp_path / "f", "proxy=lidar_filtered",
                               "matcher=sgm", "matcher.max_disp=64"))
    kept = io.read_disparity(tmp_path / "f" / "proxies" / "000000_10.png")
    assert ((kept > 0) <= (lidar > 0)).all() and (kept > 0).sum() < (lidar > 0).sum()
    np.testing.assert_array_equal(kept[kept > 0], lidar[kept > 0])
    assert filtered["all"]["d1"] <= raw["all"]["d1"]  # filtering drops bleeding points
    gt = run(proxies_cfg(synth_root, tmp_path / "gt", "proxy=gt"))
    assert gt["all"]["d1"] == 0 and gt["all"]["density"] == 100


def test_traditional_proxy_needs_a_matcher():
    with pytest.raises(ValueError, match="need a matcher: choose one with matcher=NAME"):
        revlight.build("proxy", "traditional")
    source = revlight.build("proxy", "traditional", matcher={"name": "bm", "max_disp": 8},
                            filter=None)
    batch = {"left": torch.rand(1, 3, 16, 32), "right": torch.rand(1, 3, 16, 32)}
    assert source(batch).shape == (1, 1, 16, 32)


def test_hole_filled_sgm_proxies_are_dense(synth_root, tmp_path):
    sparse = run(proxies_cfg(synth_root, tmp_path / "s", "matcher=sgm", "filter=lrc"))
    dense = run(proxies_cfg(synth_root, tmp_path / "d", "matcher=sgm", "filter=lrc",
                            "proxy.holefill=true"))
    assert sparse["all"]["density"] < 90
    assert dense["all"]["density"] == 100 and dense["all"]["overlap"] == 100
    # Filling keeps every pixel the check kept.
    s = io.read_disparity(tmp_path / "s" / "proxies" / "000000_10.png")
    d = io.read_disparity(tmp_path / "d" / "proxies" / "000000_10.png")
    np.testing.assert_array_equal(d[s > 0], s[s > 0])


def test_a_filter_that_needs_what_the_matcher_lacks_fails_when_built():
    sgm = revlight.build("matcher", "sgm", max_disp=16)
    with pytest.raises(ValueError, match=r"filter=wild's measure 'dsm' needs "
                                         r"matcher.self_cost_min\(image, radius\), which SGM "
                                         r"lacks: use matcher=bm \(BM/W\), or filter=lrc"):
        revlight.build("proxy", "traditional", matcher=sgm, filter={"name": "wild"})
    kept = revlight.build("proxy", "traditional", matcher=sgm,  # without dsm it builds
                          filter={"name": "wild", "measures": ["da", "ds", "lrc", "apkr", "uc",
                                                               "med"]})
    assert kept.filter.measures == ("da", "ds", "lrc", "apkr", "uc", "med")


def test_proxy_sheets_show_the_proxies_their_error_and_the_holes_in_grey(synth_root, tmp_path):
    from revlight.viz import INVALID, colorize_disparity

    run(proxies_cfg(synth_root, tmp_path, "task.save_viz=true", "viz.max_disp=40"))
    proxy = io.read_disparity(tmp_path / "proxies" / "000000_10.png")
    sheet = io.read_raw_image(tmp_path / "viz" / "000000_10.png", "a sheet")[:, :, ::-1]
    h, w = proxy.shape
    # image, ground truth, proxies, error, legend, colour bar: all 192 px wide
    assert sheet.shape[1] == w and sheet.shape[0] == 4 * h + 42 + 28
    panel = sheet[2 * h:3 * h]
    below = slice(20, h)  # clear of the label
    np.testing.assert_array_equal(panel[below], colorize_disparity(proxy, 40.0)[below])
    holes = proxy[below] == 0
    assert holes.any() and (panel[below][holes] == INVALID).all()
    assert len(sorted((tmp_path / "viz").glob("*.png"))) == 3
    with pytest.raises(ValueError, match="viz.max_disp must be a number of pixels > 0"):
        run(proxies_cfg(synth_root, tmp_path / "b", "task.save_viz=true", "viz.max_disp=-1"))
