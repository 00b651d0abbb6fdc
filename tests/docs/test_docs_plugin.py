"""docs/plugins.md: its example package, built from the page itself, installs and works."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from helpers import ROOT, pip, run_python

DOC = ROOT / "docs" / "plugins.md"
FENCE = re.compile(r"^```(\w+)(?: file=(\S+))?\n(.*?)^```", re.M | re.S)


def doc_blocks() -> list[tuple[str, str | None, str]]:
    """(language, file name or None, body) of every fenced block of the page."""
    return [(m[1], m[2], m[3]) for m in FENCE.finditer(DOC.read_text())]


@pytest.fixture(scope="module")
def installed_example(tmp_path_factory):
    """The example package written from the page and installed into a private folder."""
    src = tmp_path_factory.mktemp("src")
    files = {name: body for _, name, body in doc_blocks() if name}
    assert set(files) >= {"revlight-sad/pyproject.toml", "revlight-sad/revlight_sad/__init__.py",
                          "revlight-sad/revlight_sad/conf/matcher/sad.yaml"}
    for name, body in files.items():
        (src / name).parent.mkdir(parents=True, exist_ok=True)
        (src / name).write_text(body)
    site = tmp_path_factory.mktemp("site")
    pip("install", "--target", str(site), str(src / "revlight-sad"))
    return site


def test_example_registers_and_matches(installed_example, tmp_path):
    usage = [body for lang, name, body in doc_blocks()
             if lang == "python" and name is None and 'build("matcher", "sad"' in body]
    assert len(usage) == 1
    (tmp_path / "usage.py").write_text(usage[0])
    result = run_python(["usage.py"], installed_example, tmp_path)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert lines[-1] == "revlight-sad"
    values = [float(v) for v in re.findall(r"\d+\.\d*", " ".join(lines[:-1]))]
    assert len(values) == 10 and all(v == 4.0 for v in values), lines


def test_example_is_listed_and_its_config_selectable(installed_example, tmp_path):
    listing = run_python(["-m", "revlight", f"hydra.run.dir={tmp_path}/a", "task=list"],
                         installed_example, tmp_path)
    assert listing.returncode == 0, listing.stderr
    assert any(line.split() == ["matcher", "sad", "revlight-sad", "revlight_sad"]
               for line in listing.stdout.splitlines()), listing.stdout
    cfg = run_python(["-m", "revlight", f"hydra.run.dir={tmp_path}/b", "matcher=sad", "--cfg",
                      "job"], installed_example, tmp_path)
    assert cfg.returncode == 0, cfg.stderr
    assert "name: sad" in cfg.stdout and "window: 5" in cfg.stdout


def test_example_tests_pass_with_the_kit(installed_example, tmp_path):
    """The page's tests/ of the example package run, with revlight.testing as a pytest plugin."""
    tests = {name: body for _, name, body in doc_blocks()
             if name and name.startswith("revlight-sad/tests/")}
    assert set(tests) >= {"revlight-sad/tests/conftest.py", "revlight-sad/tests/test_sad.py"}
    for name, body in tests.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(body)
    (tmp_path / "pytest.ini").write_text("[pytest]\n")  # no ini file of the outer run
    result = run_python(["-m", "pytest", "-q", "-p", "no:cacheprovider", "-c",
                         str(tmp_path / "pytest.ini"), "--rootdir", str(tmp_path),
                         "revlight-sad/tests"], installed_example, tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "6 passed" in result.stdout, result.stdout
