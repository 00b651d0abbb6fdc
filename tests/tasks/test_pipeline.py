"""task=pipeline: every experiment runs on tiny data; reruns reuse, changes rerun what depends
on them, and an interrupted pipeline resumes without redoing or losing finished work."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

import revlight
from revlight.app import run
from revlight.data.io import DataError

EXPERIMENTS = sorted(p.stem for p in (Path(__file__).resolve().parents[2] / "conf" / "experiment").glob("*.yaml"))


def fast(root, out):
    """Tiny synthetic data and a fast-dev schedule (debug=tiny), on the data of its own."""
    return ["debug=tiny", f"data.root={root}", "trainer.accelerator=cpu", "test_data=null",
            f"output_dir={out}"]


def stage_dirs(out):
    return {p.name.split("-")[0]: p for p in Path(out).iterdir() if (p / "stage.json").is_file()}


@pytest.fixture(scope="module")
def shared(tmp_path_factory):
    return tmp_path_factory.mktemp("pipeline")


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_every_experiment_runs(experiment, shared):
    # One output folder for all: experiments that share a stage's inputs share its result.
    out = shared / "out"
    cfg = revlight.compose([f"+experiment={experiment}", *fast(shared / "synth", out)])
    result = run(cfg)
    stages = list(cfg.task.stages)
    assert sorted(result["stages"]) == sorted(stages)
    metrics = result["metrics"]
    assert metrics is not None and "noc" in metrics
    if "evaluate" in stages:
        assert 0 <= metrics["noc"]["d1"] <= 100


def test_rerun_reuses_and_a_change_reruns_only_what_depends_on_it(tmp_path):
    out = tmp_path / "out"
    base = ["+experiment=stereodepth_mcn_bmw", *fast(tmp_path / "synth", out)]
    first = run(revlight.compose(base))
    stamps = {s: os.stat(Path(d) / "stage.json").st_mtime_ns for s, d in first["stages"].items()}
    assert json.loads((out / "metrics.json").read_text())["noc"]["epe"] == pytest.approx(first["metrics"]["noc"]["epe"])
    again = run(revlight.compose(base))
    assert again["stages"] == first["stages"]
    assert {s: os.stat(Path(d) / "stage.json").st_mtime_ns for s, d in again["stages"].items()} == stamps
    changed = run(revlight.compose([*base, "consensus.gamma=2.0"]))
    for stage in ("proxies", "train_mcn"):
        assert changed["stages"][stage] == first["stages"][stage]
    for stage in ("distill", "train_stereo", "evaluate"):
        assert changed["stages"][stage] != first["stages"][stage]
    assert Path(first["stages"]["distill"]).is_dir()  # the earlier result is kept
    # the dataset's scale reaches the stages through the components that read it
    scaled = run(revlight.compose([*base, "data.scale.gamma=2.0"]))
    assert scaled["stages"] == changed["stages"]
    # a schedule entry reaches only the stage it sets
    longer = run(revlight.compose([*base, "schedule.stereo_steps=2"]))
    for stage in ("proxies", "train_mcn", "distill"):
        assert longer["stages"][stage] == first["stages"][stage]
    assert longer["stages"]["train_stereo"] != first["stages"]["train_stereo"]


def test_the_pipeline_wires_the_right_view_labels_as_the_authors_train(tmp_path):
    """Right-view proxies for the MCN's right-view samples, right-view consensus distilled
    from them, and the stereo network flipping and swapping on it."""
    out = tmp_path / "out"
    result = run(revlight.compose(["+experiment=stereodepth_mcn_bmw", *fast(tmp_path / "synth", out)]))
    folders = {s: Path(d) for s, d in result["stages"].items()}
    config = {s: json.loads((d / "stage.json").read_text())["config"] for s, d in folders.items()}
    assert config["proxies"]["task"]["right"] is True
    assert len(list((folders["proxies"] / "proxies_right").glob("*.png"))) == 2
    assert config["train_mcn"]["task"]["views"] == "authors"
    assert config["train_mcn"]["task"]["proxies_right"] == str(folders["proxies"] / "proxies_right")
    assert config["distill"]["task"]["right"] is True
    assert len(list((folders["distill"] / "consensus_right").glob("*.png"))) == 2
    assert config["train_stereo"]["task"]["proxies_right"] == str(folders["distill"] / "consensus_right")
    # the final table shows what the proxies and the consensus achieved beside the network
    table = (out / "metrics.md").read_text()
    assert "What each stage achieved" in table
    for stage, row in (("proxies", "proxies (training split)"),
                       ("distill", "consensus (training split)")):
        saved = json.loads((folders[stage] / "metrics.json").read_text())["noc"]
        assert f"| {row} | {saved['density']:.2f} | {saved['d1']:.2f} |" in table


def test_experiments_sharing_a_cache_dir_share_their_common_stages(tmp_path):
    cache = tmp_path / "stages"

    def experiment(name, out):
        return run(revlight.compose([f"+experiment={name}", *fast(tmp_path / "synth", out),
                                     f"task.cache_dir={cache}"]))

    first = experiment("stereodepth_mcn_bmw", tmp_path / "a")
    stamps = {s: os.stat(Path(d) / "stage.json").st_mtime_ns for s, d in first["stages"].items()}
    second = experiment("iresnet_mcn_bmw", tmp_path / "b")
    for stage in ("proxies", "train_mcn", "distill"):  # computed once, by the first
        assert second["stages"][stage] == first["stages"][stage]
        assert os.stat(Path(second["stages"][stage]) / "stage.json").st_mtime_ns == stamps[stage]
    for stage in ("train_stereo", "evaluate"):
        assert second["stages"][stage] != first["stages"][stage]
        assert Path(second["stages"][stage]).parent == cache
    for name in ("a", "b"):  # each output folder holds its table and where its stages are
        folder = tmp_path / name  # (and its lock: .revlight/, no record: the stages hold theirs)
        assert sorted(p.name for p in folder.iterdir()) == [".revlight", "metrics.json",
                                                            "metrics.md", "stages.json"]
        assert [p.name for p in (folder / ".revlight").iterdir()] == ["lock"]
    listed = json.loads((tmp_path / "b" / "stages.json").read_text())
    assert {s: v["folder"] for s, v in listed.items()} == second["stages"]


def test_an_interrupted_pipeline_resumes(tmp_path, monkeypatch):
    from revlight.consensus import Consensus

    out = tmp_path / "out"
    base = ["+experiment=mcn_bmw_arc", *fast(tmp_path / "synth", out),
            "task.stages=[proxies,train_mcn,distill]"]  # the consensus of the 2 training frames
    calls = {"n": 0}
    original = Consensus.__call__

    def dies_on_the_second_frame(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise RuntimeError("power cut")
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Consensus, "__call__", dies_on_the_second_frame)
    with pytest.raises(RuntimeError, match="power cut"):
        run(revlight.compose(base))
    done = stage_dirs(out)
    assert set(done) == {"proxies", "train_mcn"}  # distill did not finish
    distill_dir = next(p for p in out.iterdir() if p.name.startswith("distill-"))
    written = sorted((distill_dir / "consensus").glob("*.png"))
    assert len(written) == 1
    stamps = {p: os.stat(p).st_mtime_ns for p in [*written, done["proxies"] / "stage.json",
                                                  done["train_mcn"] / "checkpoints" / "last.ckpt"]}
    monkeypatch.setattr(Consensus, "__call__", original)
    result = run(revlight.compose(base))
    assert Path(result["stages"]["distill"]) == distill_dir
    assert len(list((distill_dir / "consensus").glob("*.png"))) == 2
    assert {p: os.stat(p).st_mtime_ns for p in stamps} == stamps  # nothing redone or lost
    # a stage record cut short (a full disk, an editor) is named, not a bare JSON error
    (done["proxies"] / "stage.json").write_text('{"key": ')
    with pytest.raises(DataError, match=r"proxies-\w+/stage.json: cannot be read as a stage's "
                                        r"record \(Expecting value"):
        run(revlight.compose(base))


def test_cross_dataset_experiments_evaluate_on_their_test_data():
    from revlight.pipeline import stage_config

    cfg = revlight.compose(["+experiment=psmnet_mcn_bmw_middlebury", "output_dir=/tmp/unused"])
    scfg = stage_config(cfg, "evaluate", {"data": {"split": "testing"}})
    assert scfg.data.name == "middlebury" and scfg.data.split == "trainingQ"
    assert stage_config(cfg, "train_stereo", {}).data.name == "synth"


def test_table1_rows_label_and_score_the_test_data_with_the_mcn_of_the_training_data(tmp_path):
    out = tmp_path / "out"
    result = run(revlight.compose(["+experiment=mcn_bmw_arc", *fast(tmp_path / "synth", out)]))
    folders = {s: Path(d) for s, d in result["stages"].items()}
    assert list(folders) == ["proxies", "train_mcn", "test_proxies", "test_distill"]
    config = {s: json.loads((f / "stage.json").read_text())["config"] for s, f in folders.items()}
    assert config["proxies"]["data"]["split"] == "training"
    assert config["train_mcn"]["proxies"] == str(folders["proxies"] / "proxies")
    for stage in ("test_proxies", "test_distill"):  # the held-out frames, never trained on
        assert config[stage]["data"]["split"] == "testing"
    assert config["test_distill"]["proxies"] == str(folders["test_proxies"] / "proxies")
    assert config["test_distill"]["ckpt"] == str(folders["train_mcn"] / "checkpoints" / "last.ckpt")
    final = json.loads((out / "metrics.json").read_text())
    assert final["protocol"] == "proxy" and final == json.loads(
        (folders["test_distill"] / "metrics.json").read_text())
    table = (out / "metrics.md").read_text()
    assert "| consensus (test data) |" in table and "| proxies (test data) |" in table
    assert "Protocol: proxy" in table


def test_a_test_data_without_ground_truth_stops_table1_in_one_line(tmp_path, monkeypatch):
    from revlight.data import layouts
    from revlight.data.io import DataError

    layouts.write_kitti_raw(tmp_path / "data" / "kitti_raw", n_frames=2)
    monkeypatch.setenv("REVLIGHT_DATA", str(tmp_path / "data"))
    out = tmp_path / "out"
    overrides = [o for o in fast(tmp_path / "synth", out) if o != "test_data=null"]
    with pytest.raises(DataError, match=r"kitti_raw: test_data=kitti_raw \(split "
                                        r"'kitti_raw_train'\) has no ground truth, which the "
                                        r"pipeline's test_proxies stage scores against"):
        run(revlight.compose(["+experiment=bmw", *overrides, "test_data=kitti_raw"]))
    assert not out.is_dir() or not stage_dirs(out)  # no stage ran


def test_ckpt_of_a_run_folder_predicts_with_its_network_and_writes_a_submission(tmp_path):
    from revlight.data.io import DataError

    out = tmp_path / "run"
    result = run(revlight.compose(["+experiment=stereodepth_bmw", *fast(tmp_path / "synth", out)]))
    predicted = run(revlight.compose([
        "task=predict", "debug=tiny", f"data.root={tmp_path / 'synth'}", "data.split=testing",
        f"ckpt={out}", "task.submission=true", f"output_dir={tmp_path / 'sub'}"]))
    import zipfile

    with zipfile.ZipFile(predicted["submission"]) as archive:
        assert archive.namelist() == ["disp_0/000000_10.png"]  # the one testing frame
        assert archive.read("disp_0/000000_10.png") == (
            tmp_path / "sub" / "predictions" / "000000_10.png").read_bytes()
    # the same network as the run's evaluation: its predictions are the same files
    evaluated = Path(result["stages"]["evaluate"]) / "predictions" / "000000_10.png"
    assert evaluated.read_bytes() == (tmp_path / "sub" / "predictions" / "000000_10.png").read_bytes()
    with pytest.raises(DataError, match="folder without stages.json"):
        run(revlight.compose(["task=predict", "debug=tiny", f"data.root={tmp_path / 'synth'}",
                              f"ckpt={tmp_path}", f"output_dir={tmp_path / 'x'}"]))


def test_unknown_stage_and_missing_inputs_are_named(tmp_path):
    with pytest.raises(ValueError, match="unknown pipeline stage"):
        run(revlight.compose(["task=pipeline", "task.stages=[proxies,trian_mcn]", f"output_dir={tmp_path}"]))
    with pytest.raises(ValueError, match="needs the 'proxies' stage"):
        run(revlight.compose(["task=pipeline", "task.stages=[train_mcn]", f"output_dir={tmp_path}"]))


def test_the_registered_stages_wire_only_backwards_to_outputs_that_exist():
    from revlight.pipeline import Supervised, compose_option, stages, supervisions
    from revlight.pipeline.wiring import inputs_of

    table = stages()  # revlight's own and the installed plugins' (revlight-opencv's inpaint)
    order = list(table)
    own = [name for name in order if revlight.describe("stage", name).provider == "revlight"]
    assert own == ["proxies", "train_mcn", "distill", "train_stereo", "test_proxies",
                   "test_distill", "evaluate"]
    known = supervisions({name: table[name] for name in own})
    assert known == {"proxies": "proxies", "consensus": "distill", "lidar": None,
                     "lidar_filtered": None, "gt": None, "photo": None}
    for name, row in table.items():
        compose_option("task", row.task)  # a task option of that name exists
        for supervision in known:
            for given in inputs_of(table, name, supervision):
                assert order.index(given.stage) < order.index(name), (name, given)
                table[given.stage].output(given.output)  # raises for an output it does not write
        for choice in row.choices:
            compose_option(choice.group, choice.option)
            assert isinstance(choice.when, Supervised) and row.learns


def test_stage_conditions_are_typed_and_checked():
    from omegaconf import OmegaConf

    from revlight.pipeline import Input, Labels, Output, Setting, Stage, Supervised

    task = OmegaConf.create({"supervision": "lidar"})
    stage_cfg = OmegaConf.create({"task": {"views": "authors", "right": True}})
    assert Supervised("lidar", "gt").holds(task, stage_cfg)
    assert not Supervised("consensus").holds(task, stage_cfg)
    assert Setting("task.views", "authors").holds(task, stage_cfg)
    assert Setting("task.right", True).holds(task, stage_cfg)
    assert not Setting("task.right", "true").holds(task, stage_cfg)  # values, not their text
    assert not Setting("task.absent", True).holds(task, stage_cfg)
    with pytest.raises(TypeError, match="a condition is a Supervised or Setting"):
        Stage(task="proxies", order=1, reads=(),
              inputs=(Input("proxies", "proxies", "proxies", when="task.views=authors"),))
    with pytest.raises(ValueError, match=r"its labels \['filled'\] are not among its outputs"):
        Stage(task="proxies", order=1, reads=(), outputs=(Output("proxies"),),
              labels=Labels("mine", "filled"))


def wired(overrides):
    from revlight.pipeline import wire

    cfg = revlight.compose([*overrides, "output_dir=/tmp/unused"])
    configs, inputs = wire(cfg, list(cfg.task.stages))
    return configs, {s: {(i.key, i.stage, i.output) for i in given} for s, given in inputs.items()}


def test_the_table_wires_each_supervision():
    configs, inputs = wired(["+experiment=psmnet_mcn_bmw"])
    assert configs["proxies"].task.right is True and configs["distill"].task.right is True
    assert inputs["train_mcn"] == {("proxies", "proxies", "proxies"),
                                   ("task.proxies_right", "proxies", "proxies_right")}
    assert inputs["distill"] == {("proxies", "proxies", "proxies"),
                                 ("ckpt", "train_mcn", "checkpoints/last.ckpt"),
                                 ("task.proxies_right", "proxies", "proxies_right")}
    assert inputs["train_stereo"] == {("proxies", "distill", "consensus"),
                                      ("task.proxies_right", "distill", "consensus_right")}
    assert inputs["evaluate"] == {("ckpt", "train_stereo", "checkpoints/last.ckpt")}
    assert configs["evaluate"].predictions is None
    # Table 1 rows: the test data's proxies and consensus, no stereo network, so no
    # right-view consensus; the MCN still reads the right-view proxies, unless it trains on
    # mirrored pairs
    configs, inputs = wired(["+experiment=mcn_bmw_arc"])
    assert configs["proxies"].task.right is True and configs["test_distill"].task.right is False
    assert inputs["test_distill"] == {("proxies", "test_proxies", "proxies"),
                                      ("ckpt", "train_mcn", "checkpoints/last.ckpt")}
    assert configs["test_proxies"].task.right is False
    configs, inputs = wired(["+experiment=mcn_bmw_arc", "+task.settings.train_mcn.task.views=mirror"])
    assert configs["proxies"].task.right is False
    assert inputs["train_mcn"] == {("proxies", "proxies", "proxies")}
    configs, inputs = wired(["+experiment=psmnet_sgml"])
    assert configs["proxies"].task.right is True
    assert inputs["train_stereo"] == {("proxies", "proxies", "proxies"),
                                      ("task.proxies_right", "proxies", "proxies_right")}
    # sources without files: the proxy or loss group's option of that name
    configs, inputs = wired(["+experiment=psmnet_lidar"])
    assert inputs["train_stereo"] == set() and configs["train_stereo"].proxy.name == "lidar"
    assert configs["train_stereo"].proxy.matcher is None
    configs, inputs = wired(["+experiment=psmnet_mcn_bmw", "task.supervision=lidar_filtered"])
    assert configs["train_stereo"].proxy.matcher.name == "bm"  # its ${matcher}, resolved here
    configs, inputs = wired(["+experiment=psmnet_photo"])
    assert configs["train_stereo"].loss.name == "photo"


def test_task_settings_compose_through_hydra_with_plugins():
    from revlight.pipeline import compose_option

    assert compose_option("matcher", "opencv_sgbm")["name"] == "opencv_sgbm"  # a plugin's conf/
    data = compose_option("data", "middlebury")  # its defaults list: the base and its loader
    assert data["loader"]["crop"] == [256, 512] and data["max_disp"] == 192
    assert compose_option("consensus", "r")["random_sampling"] is True  # arc's, under r's delta
    with pytest.raises(ValueError, match="no data config 'nowhere'; there are: drivingstereo, "
                                         "drivingstereo_train, eth3d"):
        compose_option("data", "nowhere")


def test_a_stage_lock_makes_a_second_taker_wait(tmp_path):
    import threading
    import time

    from revlight.pipeline.cache import locked

    path = tmp_path / ".locks" / "distill-abc"
    held, order = threading.Event(), []

    def first():
        with locked(path):
            held.set()
            time.sleep(0.3)
            order.append("first releases")

    thread = threading.Thread(target=first)
    thread.start()
    assert held.wait(120)  # (the first lock imports Lightning: seconds on a busy machine)
    with locked(path):  # another handle on the same file: waits for the first
        order.append("second holds")
    thread.join()
    assert order == ["first releases", "second holds"]
