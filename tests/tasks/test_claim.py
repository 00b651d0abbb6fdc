"""An output folder's claim: one writer at a time (real processes), and files tied to the
settings that made them (a rerun with other settings stops and names them; the same
settings resume; a fresh start that did not finish must be started afresh again)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

import revlight
from revlight.app import run
from revlight.data import io
from revlight.data.io import DataError
from revlight.tasks.trainers import remove_stale_temporaries


@pytest.fixture
def root(synth_root):
    """The test kit's tiny synthetic dataset (debug=tiny's: 2 + 1 frames of 64 x 128)."""
    return synth_root


def proxies(root: Path, out: Path, *extra: str):
    return run(revlight.compose(["task=proxies", "debug=tiny", f"data.root={root}",
                                 f"output_dir={out}", *extra]))


def test_the_same_settings_resume_and_other_settings_stop_naming_what_differs(root, tmp_path):
    out = tmp_path / "bmw"
    proxies(root, out)
    record = json.loads((out / ".revlight" / "proxies.json").read_text())
    assert record["settings"]["proxy.matcher.name"] == "bm" and not record["pending"]
    first = {p.name: p.read_bytes() for p in (out / "proxies").iterdir()}
    proxies(root, out, "task.num_workers=0", "data.limit=1")  # how it runs: the same files
    with pytest.raises(DataError, match=r"holds the files of task=proxies with other settings "
                                        r"\(proxy.filter.name: wild -> lrc; proxy.matcher.name: "
                                        r"bm -> sgm.*rerun with task.overwrite=true"):
        proxies(root, out, "matcher=sgm", "filter=lrc")
    assert {p.name: p.read_bytes() for p in (out / "proxies").iterdir()} == first
    proxies(root, out, "matcher=sgm", "filter=lrc", "task.overwrite=true")
    assert json.loads((out / ".revlight" / "proxies.json").read_text())["settings"][
        "proxy.matcher.name"] == "sgm"
    assert {p.name: p.read_bytes() for p in (out / "proxies").iterdir()} != first
    proxies(root, out, "matcher=sgm", "filter=lrc")  # the new settings now resume
    with pytest.raises(DataError, match="other settings"):
        proxies(root, out)


def test_an_unfinished_fresh_start_must_be_started_afresh_again(root, tmp_path, monkeypatch):
    out = tmp_path / "p"
    proxies(root, out)

    def fail(*args, **kwargs):
        raise DataError(out / "proxies" / "x.png", "could not be written (No space left)")

    monkeypatch.setattr(io, "write_disparity", fail)
    with pytest.raises(DataError, match="No space left"):
        proxies(root, out, "matcher=sgm", "filter=lrc", "task.overwrite=true")
    monkeypatch.undo()
    assert json.loads((out / ".revlight" / "proxies.json").read_text())["pending"]
    with pytest.raises(DataError, match=r"fresh start of task=proxies here "
                                        r"\(task.overwrite=true\) did not finish"):
        proxies(root, out, "matcher=sgm", "filter=lrc")
    proxies(root, out, "matcher=sgm", "filter=lrc", "task.overwrite=true")
    assert not json.loads((out / ".revlight" / "proxies.json").read_text())["pending"]
    proxies(root, out, "matcher=sgm", "filter=lrc")


def test_evaluate_from_another_checkpoint_into_the_same_folder_stops(root, tmp_path):
    def train(out: Path, seed: int) -> Path:
        run(revlight.compose(["task=train_stereo", "debug=tiny", f"data.root={root}",
                              "backbone=stereodepth", "trainer.max_steps=1", f"seed={seed}",
                              f"proxies={root / 'training' / 'disp_occ_0'}",
                              f"output_dir={out}"]))
        return out / "checkpoints" / "last.ckpt"

    a, b = train(tmp_path / "a", 0), train(tmp_path / "b", 1)
    evaluate = lambda ckpt, *extra: run(revlight.compose([  # noqa: E731
        "task=evaluate", "debug=tiny", f"data.root={root}", "data.split=testing",
        f"ckpt={ckpt}", f"output_dir={tmp_path / 'eval'}", *extra]))
    first = evaluate(a)
    with pytest.raises(DataError, match=r"ckpt: file sha256:\w+ -> file sha256:\w+"):
        evaluate(b)
    assert evaluate(a) == first  # the same checkpoint resumes (its predictions kept)
    assert evaluate(b, "task.overwrite=true") != first  # predicted again by b
    # a training continued with other settings into its folder stops too; a longer run of the
    # same training does not
    with pytest.raises(DataError, match=r"task=train_stereo with other settings \(seed: 0 -> 2\)"
                                        r".*task.resume=false"):
        train(tmp_path / "a", 2)


def holder(out: Path, seconds: float) -> subprocess.Popen:
    code = ("import sys, time\nfrom pathlib import Path\n"
            "from revlight.tasks.claim import locked_folder\n"
            f"with locked_folder(Path({str(out)!r}), 'proxies'):\n"
            "    print('held', flush=True)\n"
            f"    time.sleep({seconds})\n")
    process = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert process.stdout.readline().strip() == "held"
    return process


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX processes")
def test_a_second_task_into_a_folder_in_use_stops_at_once_naming_the_holder(root, tmp_path):
    out = tmp_path / "busy"
    process = holder(out, 60)
    try:
        start = time.monotonic()
        result = subprocess.run(
            [sys.executable, "-m", "revlight", "task=proxies", "debug=tiny",
             f"data.root={root}", f"output_dir={out}", f"hydra.run.dir={tmp_path / 'run'}"],
            capture_output=True, text=True, cwd=tmp_path, timeout=120)
        assert time.monotonic() - start < 60  # at once, not after the holder
        assert result.returncode == 1 and "Traceback" not in result.stderr
        (line,) = [l for l in result.stderr.splitlines() if l.startswith("error:")]
        assert f"{out}: output folder in use by process {process.pid} on " in line, line
        assert "(task=proxies, since " in line and "choose another output_dir" in line
        assert not (out / "proxies").exists()
    finally:
        process.kill()
        process.wait()
    proxies(root, out)  # the holder gone (killed: the kernel releases its lock), it runs
    assert len(list((out / "proxies").glob("*.png"))) == 2
    assert not (out / ".revlight" / "owner.json").exists()


def test_a_temporary_file_is_removed_only_when_its_writer_is_gone(tmp_path):
    folder = tmp_path / "checkpoints"
    folder.mkdir()
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                              capture_output=True, text=True).stdout.strip()
        mine = folder / f".last.ckpt.{live.pid}.abc123.tmp"
        stale = folder / f".last.ckpt.{gone}.xyz789.tmp"
        older = folder / ".last.ckpt.k2j4h5.tmp"  # no pid: an older revlight's
        for path in (mine, stale, older):
            path.write_bytes(b"x")
        remove_stale_temporaries(tmp_path)
        assert mine.exists() and not stale.exists() and not older.exists()
    finally:
        live.kill()
        live.wait()



def test_an_atomic_write_names_its_writer_in_its_temporary_file(tmp_path, monkeypatch):
    seen = []
    real = os.replace
    monkeypatch.setattr(os, "replace", lambda src, dst: (seen.append(Path(src).name),
                                                          real(src, dst)))
    io.atomic_write_text(tmp_path / "f.txt", "x")
    (name,) = seen
    assert name.startswith(f".f.txt.{os.getpid()}.") and name.endswith(".tmp")


def test_a_corrupt_record_is_named(root, tmp_path):
    out = tmp_path / "p"
    proxies(root, out)
    (out / ".revlight" / "proxies.json").write_text("{not json")
    with pytest.raises(DataError, match=r"proxies.json: cannot be read as revlight's record"):
        proxies(root, out)


def test_a_run_that_failed_before_writing_anything_records_nothing(root, tmp_path):
    from revlight.registry import ArgumentError

    out = tmp_path / "p"
    with pytest.raises(ArgumentError, match="limitt"):
        proxies(root, out, "+data.limitt=1")  # a mistyped key: nothing computed
    assert not (out / ".revlight" / "proxies.json").exists()
    proxies(root, out)  # the corrected command is not "other settings"
    assert json.loads((out / ".revlight" / "proxies.json").read_text())["key"]
