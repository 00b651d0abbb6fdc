"""The plugin's pipeline stage: OpenCV's inpainting of the proxies, registered as a stage
that the stereo training can learn from (``task.supervision=inpainted``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import revlight
from revlight.app import run


def test_inpaint_keeps_every_proxy_and_fills_a_plane_within_a_tenth_of_a_pixel():
    from revlight_opencv.inpaint import inpaint

    rows, cols = np.mgrid[0:48, 0:96].astype(np.float32)
    plane = 4.0 + 0.05 * cols + 0.02 * rows  # a slanted plane, 4-9.7 px
    rng = np.random.default_rng(0)
    sparse = np.where(rng.random(plane.shape) < 0.15, plane, 0.0).astype(np.float32)
    filled = inpaint(sparse, radius=5)
    known = sparse > 0
    assert np.array_equal(filled[known], sparse[known])  # the proxies as they were
    assert (filled > 0).all()
    assert np.abs(filled - plane)[~known].mean() < 0.1
    telea = inpaint(sparse, radius=5, method="telea")  # fast marching: far off a slanted plane
    assert np.abs(telea - plane)[~known].mean() > 0.5
    assert np.array_equal(inpaint(np.zeros((4, 5), np.float32)), np.zeros((4, 5)))  # none: none
    with pytest.raises(ValueError, match="inpaint method 'bilinear': use one of ns, telea"):
        inpaint(sparse, method="bilinear")


def test_the_stage_is_registered_by_the_plugin_between_the_proxies_and_the_stereo_training():
    from revlight.pipeline import stages, supervisions

    entry = revlight.describe("stage", "inpaint")
    assert entry.provider == "revlight-opencv" and entry.module == "revlight_opencv.inpaint"
    table = stages()
    order = list(table)
    assert order.index("proxies") < order.index("inpaint") < order.index("train_stereo")
    assert supervisions(table)["inpainted"] == "inpaint"


def test_a_stereo_network_learns_from_the_inpainted_proxies_in_the_pipeline(tmp_path):
    out = tmp_path / "out"
    cfg = revlight.compose([
        "+experiment=stereodepth_bmw", "debug=tiny", f"data.root={tmp_path / 'synth'}",
        "trainer.accelerator=cpu", "test_data=null", f"output_dir={out}",
        "task.stages=[proxies,inpaint,train_stereo,evaluate]", "task.supervision=inpainted"])
    result = run(cfg)
    folders = {s: Path(d) for s, d in result["stages"].items()}
    assert list(folders) == ["proxies", "inpaint", "train_stereo", "evaluate"]
    config = {s: json.loads((f / "stage.json").read_text()) for s, f in folders.items()}
    inpainted = folders["inpaint"]
    assert config["inpaint"]["config"]["proxies"] == str(folders["proxies"] / "proxies")
    # flip-and-swap reads the right view, so both views are inpainted from both proxies
    assert config["inpaint"]["config"]["task"]["right"] is True
    assert config["train_stereo"]["config"]["proxies"] == str(inpainted / "proxies")
    assert config["train_stereo"]["config"]["task"]["proxies_right"] == str(inpainted / "proxies_right")
    assert config["train_stereo"]["upstream"] == {"inpaint": config["inpaint"]["key"]}
    proxies = config["proxies"]["result"]["noc"]["density"]
    dense = config["inpaint"]["result"]["noc"]["density"]
    assert proxies < 50 and dense == pytest.approx(100.0)
    table = (out / "metrics.md").read_text()
    assert "| inpainted proxies (training split) |" in table
    again = run(cfg)  # every stage reused
    assert again["stages"] == result["stages"]
