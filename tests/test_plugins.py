"""Plugin discovery through entry points: fake installed distributions, and revlight-opencv."""

from __future__ import annotations

import importlib.metadata
import textwrap
import warnings
from pathlib import Path

import pytest
import torch

import revlight
from revlight import plugins
from revlight.registry import RegistryError


def write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text))


def fake_distribution(root: Path, dist: str, entry: str, files: dict[str, str]) -> None:
    """An installed distribution as importlib.metadata sees one: a dist-info and its files."""
    info = root / f"{dist.replace('-', '_')}-0.1.dist-info"
    write(info / "METADATA", f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    write(info / "entry_points.txt", f"[revlight.plugins]\n{entry}\n")
    for name, text in files.items():
        write(root / name, text)


GOOD = {
    "fakeplug_good/__init__.py": """
        import torch
        import revlight

        @revlight.register("matcher", "fakeplug_absdiff")
        class AbsDiff(revlight.Matcher):
            def cost_volume(self, left, right):
                return revlight.build_cost_volume(
                    left, right, self.max_disp, lambda l, r: (l - r).abs().mean(1))

        @revlight.register("task", "fakeplug_hello")
        def hello(cfg):
            from pathlib import Path
            out = Path(cfg.output_dir)
            out.mkdir(parents=True, exist_ok=True)
            (out / "hello.txt").write_text(f"{cfg.task.greeting} {cfg.matcher.max_disp}")
            return "done"
    """,
    "fakeplug_good/conf/matcher/fakeplug_absdiff.yaml": "name: fakeplug_absdiff\nmax_disp: 8\n",
    "fakeplug_good/conf/task/fakeplug_hello.yaml": "name: fakeplug_hello\ngreeting: hi\n",
}
BROKEN = {
    "fakeplug_broken/__init__.py": """
        import revlight

        revlight.register("matcher", "fakeplug_half", "fakeplug_broken:Half")
        raise ImportError("needs libfoo, which is not installed")
    """,
    "fakeplug_broken/conf/matcher/fakeplug_broken_sgm.yaml": "name: fakeplug_broken_sgm\n",
}
CALLABLE = {
    "fakeplug_call/__init__.py": "",
    "fakeplug_call/setup.py": """
        import revlight

        def register_all():
            revlight.register("filter", "fakeplug_all", "fakeplug_call.setup:KeepAll")

        class KeepAll:
            def __call__(self, matching, left, right, matcher=None):
                return matching.disparity >= 0
    """,
}


@pytest.fixture
def fake_plugins(tmp_path, monkeypatch, isolated_registries):
    fake_distribution(tmp_path, "fakeplug-good", "good = fakeplug_good", GOOD)
    fake_distribution(tmp_path, "fakeplug-broken", "broken = fakeplug_broken", BROKEN)
    fake_distribution(tmp_path, "fakeplug-call", "call = fakeplug_call.setup:register_all",
                      CALLABLE)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv(plugins.ENV_DISABLE, raising=False)
    plugins.reset()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        revlight.available("matcher")  # the first query loads every plugin
    return tmp_path, [w for w in caught if issubclass(w.category, RuntimeWarning)]


def test_entry_points_are_discovered_and_credited(fake_plugins):
    assert "fakeplug_absdiff" in revlight.available("matcher")
    entry = revlight.describe("matcher", "fakeplug_absdiff")
    assert entry.provider == "fakeplug-good" and entry.module == "fakeplug_good"
    lazy = revlight.describe("filter", "fakeplug_all")  # registered by a callable, lazily
    assert lazy.provider == "fakeplug-call" and not lazy.loaded
    assert lazy.module == "fakeplug_call.setup"
    packages = {p.package for p in plugins.loaded()}
    assert {"fakeplug-good", "fakeplug-broken", "fakeplug-call", "revlight-opencv"} <= packages


def test_plugin_matcher_built_by_name(fake_plugins):
    g = torch.Generator().manual_seed(0)
    texture = torch.rand(1, 3, 8, 40, generator=g)
    left, right = texture[..., :36], texture[..., 4:]
    matching = revlight.build("matcher", "fakeplug_absdiff", max_disp=8)(left, right)
    assert (matching.disparity[..., 4:] == 4).all()


def test_broken_plugin_warns_once_and_core_keeps_working(fake_plugins):
    _, caught = fake_plugins
    messages = [str(w.message) for w in caught]
    assert len(messages) == 1, messages
    assert "revlight plugin package 'fakeplug-broken'" in messages[0]
    assert "needs libfoo" in messages[0]
    assert "list" in revlight.available("task")
    assert "fakeplug_absdiff" in revlight.available("matcher")
    # What it registered before failing is withdrawn: its components are unavailable.
    assert "fakeplug_half" not in revlight.available("matcher")


def test_component_of_broken_plugin_reraises_its_cause(fake_plugins):
    with pytest.raises(RegistryError) as info:
        revlight.build("matcher", "fakeplug_broken_sgm", max_disp=4)
    message = str(info.value)
    assert "comes from plugin package 'fakeplug-broken', which failed to load" in message
    assert "needs libfoo" in message
    assert isinstance(info.value.__cause__, ImportError)
    # A name no plugin claims still mentions the failed plugin as a possible provider.
    with pytest.raises(RegistryError, match="'fakeplug-broken' failed to load and may provide"):
        revlight.describe("matcher", "nothing_like_this")


def test_plugin_configs_are_selectable_by_name(fake_plugins, tmp_path):
    cfg = revlight.compose(["matcher=fakeplug_absdiff", "task=fakeplug_hello",
                            f"output_dir={tmp_path / 'out'}"])
    assert cfg.matcher.name == "fakeplug_absdiff" and cfg.matcher.max_disp == 8
    matcher = revlight.build_from_config("matcher", cfg.matcher)
    assert matcher.max_disp == 8
    # A task provided by a plugin runs through the app like a built-in one.
    from revlight.app import run

    assert run(cfg) == "done"
    assert (tmp_path / "out" / "hello.txt").read_text() == "hi 8"


def test_no_plugins_switch(monkeypatch, isolated_registries):
    calls = []
    monkeypatch.setattr(plugins, "entry_points", lambda: calls.append(1) or [])
    monkeypatch.setenv(plugins.ENV_DISABLE, "1")
    plugins.reset()
    revlight.available("matcher")
    assert calls == [] and plugins.conf_dirs() == []
    with pytest.raises(RegistryError, match=r"plugins are off \(REVLIGHT_NO_PLUGINS is set\)"):
        revlight.describe("matcher", "from_some_plugin")
    monkeypatch.setenv(plugins.ENV_DISABLE, "0")
    revlight.available("matcher")
    assert calls == [1]
    revlight.available("matcher")  # loaded once only
    assert calls == [1]


def test_entry_point_objects_and_bad_objects(monkeypatch, isolated_registries, tmp_path):
    write(tmp_path / "fakeplug_obj.py", "VALUE = 3\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    ep = importlib.metadata.EntryPoint("obj", "fakeplug_obj:VALUE", plugins.GROUP)
    with pytest.warns(RuntimeWarning, match="neither a module nor a callable"):
        (plugin,) = plugins.load([ep])
    assert plugin.package == "fakeplug_obj" and isinstance(plugin.error, TypeError)


def test_installed_opencv_plugin_is_found():
    assert {"opencv_sgbm", "opencv_bm"} <= set(revlight.available("matcher"))
    entry = revlight.describe("matcher", "opencv_sgbm")
    assert entry.provider == "revlight-opencv"
    assert entry.module == "revlight_opencv.matchers"
    conf = dict(plugins.conf_dirs())["revlight-opencv"]
    assert (conf / "matcher" / "opencv_sgbm.yaml").is_file()


@pytest.mark.parametrize("failure", ["import sys; sys.exit(3)", "raise SystemExit('bye')",
                                     "raise RecursionError('deep')"])
def test_a_plugin_that_exits_at_import_warns_and_the_core_goes_on(failure, tmp_path, monkeypatch,
                                                                  isolated_registries):
    fake_distribution(tmp_path, "fakeplug-exit", "exit = fakeplug_exit",
                      {"fakeplug_exit/__init__.py": failure + "\n"})
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv(plugins.ENV_DISABLE, raising=False)
    plugins.reset()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert "list" in revlight.available("task")  # the core is there
    messages = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    assert len(messages) == 1 and "revlight plugin package 'fakeplug-exit'" in messages[0]


def test_ctrl_c_while_a_plugin_loads_stops(tmp_path, monkeypatch, isolated_registries):
    fake_distribution(tmp_path, "fakeplug-ctrlc", "ctrlc = fakeplug_ctrlc",
                      {"fakeplug_ctrlc/__init__.py": "raise KeyboardInterrupt\n"})
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv(plugins.ENV_DISABLE, raising=False)
    plugins.reset()
    with pytest.raises(KeyboardInterrupt):
        revlight.available("task")
    plugins.reset()
