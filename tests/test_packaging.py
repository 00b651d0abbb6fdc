"""A regular (non-editable) install ships the configs of revlight and of revlight-opencv."""

from __future__ import annotations

import shutil
import zipfile

from helpers import ROOT, pip, run_python


def test_wheels_ship_configs(tmp_path):
    src = tmp_path / "src"
    for name in ("revlight", "conf", "plugins"):
        shutil.copytree(ROOT / name, src / name,
                        ignore=shutil.ignore_patterns("__pycache__", "*.egg-info", "build"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    wheels = tmp_path / "wheels"
    pip("wheel", "-w", str(wheels), str(src), str(src / "plugins" / "revlight-opencv"))
    (core,) = wheels.glob("revlight-*.whl")
    (plugin,) = wheels.glob("revlight_opencv-*.whl")
    core_names = set(zipfile.ZipFile(core).namelist())
    assert {"revlight/conf/config.yaml", "revlight/conf/task/list.yaml",
            "revlight/conf/trainer/default.yaml", "revlight/registry.py"} <= core_names
    entry_points = next(n for n in core_names if n.endswith("entry_points.txt"))
    assert "revlight = revlight.app:main" in zipfile.ZipFile(core).read(entry_points).decode()
    plugin_names = set(zipfile.ZipFile(plugin).namelist())
    assert "revlight_opencv/conf/matcher/opencv_sgbm.yaml" in plugin_names
    # The kit ships with the core; the plugin's own tests stay in its source tree.
    assert "revlight/testing.py" in core_names
    assert not [n for n in plugin_names | core_names if n.startswith("tests/") or "/tests/" in n]

    # Installed from the wheels alone, the app finds its configs and the plugin's.
    site = tmp_path / "site"
    pip("install", "--target", str(site), str(core), str(plugin))
    probe = run_python(["-c", "import revlight, revlight_opencv; print(revlight.__file__); "
                              "print(revlight_opencv.__file__)"], site, tmp_path)
    assert probe.stdout.splitlines() == [str(site / "revlight" / "__init__.py"),
                                         str(site / "revlight_opencv" / "__init__.py")]
    result = run_python(["-m", "revlight", f"hydra.run.dir={tmp_path}/run", "task=list",
                         "matcher=opencv_bm"], site, tmp_path)
    assert result.returncode == 0, result.stderr
    assert "opencv_bm" in result.stdout
