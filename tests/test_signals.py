"""SIGTERM (what a cluster scheduler sends before it kills a job) and SIGINT (Ctrl+C): a
real process, a real signal. A per-frame task ends before its next frame and a training at
the end of its step, each with one line and exit status 143 (SIGTERM) or 130 (SIGINT); what
was written is kept and the same command resumes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from revlight import stopping

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")


def start(tmp_path: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "revlight", f"hydra.run.dir={tmp_path / 'run'}",
                             *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=tmp_path, env={**os.environ, "PYTHONUNBUFFERED": "1"})


def synth(tmp_path: Path, data: list[str]) -> None:
    """The synthetic dataset of ``data`` (its overrides), written by ``task=synth``."""
    made = subprocess.run([sys.executable, "-m", "revlight", "task=synth", *data,
                           f"hydra.run.dir={tmp_path / 'run'}"], capture_output=True,
                          text=True, cwd=tmp_path, timeout=300)
    assert made.returncode == 0, made.stderr


def terminate_when(process: subprocess.Popen, ready, timeout: float = 120,
                   signum: int = signal.SIGTERM) -> tuple[int, str]:
    """Signal ``process`` once ``ready()`` holds; its exit status and stderr."""
    deadline = time.monotonic() + timeout
    while not ready():
        assert process.poll() is None, f"ended before the signal: {process.communicate()[1]}"
        assert time.monotonic() < deadline, "never ready"
        time.sleep(0.05)
    process.send_signal(signum)
    _, err = process.communicate(timeout=timeout)
    return process.returncode, err


def test_the_stop_status_is_a_sigterm_exit():
    assert stopping.EXIT_STATUS == 143


@pytest.mark.parametrize(("signum", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_per_frame_task_stops_before_its_next_frame_and_resumes(tmp_path, signum, status):
    data = [f"data.root={tmp_path / 'data'}", "debug=tiny", "data.n_train=80", "data.limit=80"]
    synth(tmp_path, data)
    out = tmp_path / "proxies"
    args = ["task=proxies", *data, f"output_dir={out}", "task.save_viz=true"]
    written = lambda: len(list((out / "proxies").glob("*.png"))) if (out / "proxies").is_dir() else 0  # noqa: E731
    ended, err = terminate_when(start(tmp_path, *args), lambda: written() >= 1, signum=signum)
    assert ended == status, err
    name = signal.Signals(signum).name
    assert err.count("error:") == 1 and f"error: stopped by {name} after" in err, err
    assert "Traceback" not in err
    kept = written()
    assert 1 <= kept < 80
    assert not list((out / "proxies").glob("*.tmp*"))  # every file written whole
    again = subprocess.run([sys.executable, "-m", "revlight", *args,
                            f"hydra.run.dir={tmp_path / 'run'}"], capture_output=True,
                           text=True, cwd=tmp_path, timeout=300)
    assert again.returncode == 0, again.stderr
    assert written() == 80
    assert f"{kept} kept from an earlier run" in again.stderr


@pytest.mark.parametrize(("signum", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_training_stops_at_the_end_of_its_step_with_one_line(tmp_path, signum, status):
    data = [f"data.root={tmp_path / 'data'}", "debug=tiny"]
    synth(tmp_path, data)
    out = tmp_path / "train"
    process = start(tmp_path, "task=train_stereo", *data, "backbone=stereodepth",
                    "trainer.accelerator=cpu", "trainer.max_steps=100000",
                    "task.checkpoint_every=1", f"output_dir={out}",
                    f"proxies={tmp_path / 'data' / 'training' / 'disp_occ_0'}")
    ended, err = terminate_when(process, (out / "checkpoints" / "last.ckpt").is_file,
                                signum=signum)
    assert ended == status, err
    name = signal.Signals(signum).name
    assert err.count("error:") == 1 and f"error: stopped by {name} at the end of" in err, err
    assert "Traceback" not in err
    assert (out / "checkpoints" / "last.ckpt").is_file()


def test_a_pipeline_stops_in_its_running_stage_and_marks_it_not_done(tmp_path):
    data = [f"data.root={tmp_path / 'data'}", "debug=tiny", "data.n_train=80", "data.limit=80"]
    synth(tmp_path, data)
    out = tmp_path / "pipe"
    args = ["task=pipeline", "task.stages=[proxies,train_mcn]", *data, f"output_dir={out}"]
    written = lambda: len(list(out.glob("proxies-*/proxies/*.png")))  # noqa: E731
    status, err = terminate_when(start(tmp_path, *args), lambda: written() >= 1)
    assert status == 143, err
    assert err.count("error:") == 1 and "error: stopped by SIGTERM after" in err, err
    (stage,) = out.glob("proxies-*")
    assert not (stage / "stage.json").exists()  # the stage is not marked done
    assert not list(out.glob("train_mcn-*"))  # and the next one never started
    assert 1 <= written() < 80
