"""The Registry class, each test on a fresh registry, and the process-wide API."""

from __future__ import annotations

import sys
import textwrap

import pytest

import revlight
from revlight.registry import Contract, ContractError, Registry, RegistryError


class Thing:
    def __init__(self, size: int, colour: str = "red"):
        self.size, self.colour = size, colour


@pytest.fixture
def reg():
    return Registry("widget", Contract("a Thing", lambda o: isinstance(o, Thing), "a Thing"))


def test_register_decorator_and_build(reg):
    @reg.register("box")
    class Box(Thing):
        pass

    obj = reg.build("box", size=3, colour="blue")
    assert isinstance(obj, Box) and obj.size == 3 and obj.colour == "blue"
    assert reg.available() == ["box"]
    assert reg.get("box") is Box


def test_register_direct_returns_target(reg):
    assert reg.register("thing", Thing) is Thing
    assert reg.build("thing", size=1).colour == "red"


def test_entry_describes_provider_and_module(reg):
    reg.register("thing", Thing)
    entry = reg.describe("thing")
    assert entry.module == __name__
    assert entry.provider == __name__.partition(".")[0]  # not installed: top-level name
    assert entry.kind == "widget" and entry.name == "thing"


def test_lazy_entry_is_imported_only_when_built(tmp_path, monkeypatch):
    (tmp_path / "lazymod_reg.py").write_text(textwrap.dedent("""
        class Lazy:
            def __init__(self, n: int = 1):
                self.n = n
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    reg = Registry("widget", builtins={"lazy": "lazymod_reg:Lazy"})
    assert reg.available() == ["lazy"]
    entry = reg.describe("lazy")
    assert entry.module == "lazymod_reg" and entry.provider == "revlight"
    assert not entry.loaded and "lazymod_reg" not in sys.modules
    assert reg.build("lazy", n=4).n == 4
    assert "lazymod_reg" in sys.modules and entry.loaded
    sys.modules.pop("lazymod_reg")


def test_lazy_entry_that_fails_to_import_names_target():
    reg = Registry("widget", builtins={"ghost": "no_such_module_xyz:Ghost"})
    with pytest.raises(RegistryError, match=r"widget 'ghost' .*no_such_module_xyz:Ghost") as info:
        reg.build("ghost")
    assert isinstance(info.value.__cause__, ModuleNotFoundError)


def test_lazy_target_must_name_an_attribute(reg):
    with pytest.raises(ValueError, match="module:Attr"):
        reg.register("bad", "just_a_module")


def test_unknown_name_lists_names_providers_and_close_matches(reg):
    reg.add("opencv_sgbm", Thing, provider="revlight-opencv")
    reg.add("sgm", Thing, provider="revlight")
    reg.add("bm", Thing, provider="revlight")
    with pytest.raises(RegistryError) as info:
        reg.build("sgbm", size=1)
    message = str(info.value)
    assert "no widget 'sgbm'" in message
    assert "registered: bm, opencv_sgbm (from revlight-opencv), sgm" in message
    assert "did you mean" in message and "'opencv_sgbm' (from revlight-opencv)" in message
    assert "'sgm' (from revlight)" in message


def test_unknown_name_in_empty_registry(reg):
    with pytest.raises(RegistryError, match="no widget 'x'; registered: none"):
        reg.describe("x")


def test_unknown_argument_names_accepted_ones(reg):
    reg.register("thing", Thing)
    with pytest.raises(TypeError) as info:
        reg.build("thing", size=1, colur="blue")
    message = str(info.value)
    assert "unexpected argument(s) 'colur'" in message
    assert "accepted: size, colour" in message
    assert "(did you mean 'colour' for 'colur'?)" in message


def test_missing_argument_is_named(reg):
    reg.register("thing", Thing)
    with pytest.raises(TypeError, match=r"needs argument\(s\) 'size'; accepted: size, colour"):
        reg.build("thing")


def test_var_keyword_factory_takes_any_argument(reg):
    def factory(**kwargs):
        thing = Thing(1)
        thing.extra = kwargs
        return thing

    reg.register("free", factory)
    assert reg.build("free", anything=2).extra == {"anything": 2}


def test_contract_violation_is_reported(reg):
    reg.register("liar", lambda: "not a thing")
    with pytest.raises(ContractError, match=r"widget 'liar' .* built str, which is not a Thing"):
        reg.build("liar")


def test_duplicate_name_is_refused_unless_overridden(reg):
    reg.register("thing", Thing)
    reg.register("thing", Thing)  # the same object again is harmless

    class Other(Thing):
        pass

    with pytest.raises(RegistryError, match="already registered"):
        reg.register("thing", Other)
    reg.register("thing", Other, override=True)
    assert reg.get("thing") is Other


def test_hook_runs_before_lookups():
    calls = []
    reg = Registry("widget", hook=lambda: calls.append(1))
    reg.register("thing", Thing)
    assert calls == []  # registering never triggers it
    reg.available()
    "thing" in reg
    reg.describe("thing")
    assert len(calls) == 3


def test_build_logs_name_and_provider(reg, caplog):
    reg.add("thing", Thing, provider="some-package")
    with caplog.at_level("INFO", logger="revlight"):
        reg.build("thing", size=2)
    assert f"building widget 'thing' from some-package ({__name__})" in caplog.text


def test_global_api_kinds_and_builtins():
    for kind in ("matcher", "filter", "completion", "consensus", "backbone", "proxy", "dataset",
                 "loss", "task"):
        assert kind in revlight.KINDS
        assert isinstance(revlight.available(kind), list)
    assert "list" in revlight.available("task")
    assert revlight.describe("task", "list").provider == "revlight"


def test_unknown_kind_suggests_one():
    with pytest.raises(RegistryError, match="no component kind 'matchers'.*did you mean 'matcher'"):
        revlight.available("matchers")


def test_global_register_and_build(isolated_registries):
    @revlight.register("filter", "everything_test")
    class Everything:
        def __call__(self, matching, left, right, matcher=None):
            return matching.disparity >= 0

    assert "everything_test" in revlight.available("filter")
    assert isinstance(revlight.build("filter", "everything_test"), Everything)


def test_build_from_config_passes_keys_as_arguments(isolated_registries):
    from omegaconf import OmegaConf

    revlight.register("filter", "sized_test", Thing)
    with pytest.raises(ContractError):  # a Thing is not callable: the filter contract says so
        revlight.build_from_config("filter", OmegaConf.create({"name": "sized_test", "size": 2}))
    with pytest.raises(RegistryError, match="no 'name' key"):
        revlight.build_from_config("filter", {"size": 2})


def test_builtin_filter_none_keeps_valid_pixels():
    import torch

    matching = revlight.Matching(disparity=torch.tensor([[[[0.0, 1.5], [3.0, 0.0]]]]))
    mask = revlight.build("filter", "none")(matching, None, None, None)
    assert mask.dtype == torch.bool
    assert mask.tolist() == [[[[False, True], [True, False]]]]
