"""Every default written in a config equals the default of the code it configures.

A component's option (``conf/matcher/bm.yaml``...) and a training task's config
(``conf/task/train_mcn.yaml``) restate the defaults of the signature they are passed to, so
that a user reads every setting in one file; this test keeps the two from drifting apart. A
value that reads the dataset (``${oc.select:data.max_disp,192}``) is compared through its
fallback, the value without a dataset; a default of None that the component replaces by its
own (a backbone's ``loss_weights``) is compared with what the built component holds.
"""

from __future__ import annotations

import inspect
import re
from typing import Any

import pytest

import revlight
from revlight import plugins
from revlight.backbones.module import StereoModule
from revlight.completion.module import MCNModule
from revlight.registry import registry

from test_config import CONF, OPTIONS

#: revlight's conf/ and the plugins'.
ROOTS = [CONF] + [conf for _, conf in plugins.conf_dirs()]
#: Groups whose options configure a registered component of the same kind.
COMPONENT_GROUPS = ("matcher", "filter", "completion", "backbone", "consensus", "loss", "proxy")
#: ``${oc.select:KEY,FALLBACK}``: a dataset's value, or the fallback without one.
SELECT = re.compile(r"^\$\{oc\.select:[^,]+,(.*)\}$")
#: Training tasks' keys and the module parameters they set, where the names differ.
TASK_MODULES = {"train_mcn": MCNModule, "train_stereo": StereoModule}


def plain(value: Any) -> Any:
    """A config value as the code would hold it: the fallback of a dataset lookup, lists as
    tuples."""
    if isinstance(value, str) and (match := SELECT.match(value)):
        fallback = match.group(1).strip()
        value = {"null": None, "true": True, "false": False}.get(fallback, fallback)
        for kind in (int, float):
            try:
                return kind(value)
            except (TypeError, ValueError):
                pass
    return tuple(plain(v) for v in value) if isinstance(value, list) else value


def differences(values: dict[str, Any], factory: Any, built: Any = None) -> list[str]:
    """The keys of ``values`` whose value is not the default of ``factory``'s parameter of
    that name (a default of None: ``built``'s attribute of that name, when given)."""
    found = []
    for key, parameter in inspect.signature(factory).parameters.items():
        if key not in values or parameter.default is inspect.Parameter.empty:
            continue
        if (isinstance(values[key], str) and values[key].startswith("${")
                and not SELECT.match(values[key])):
            continue  # another node of the config (proxy.matcher: ${matcher}), not a default
        default, value = plain(parameter.default), plain(values[key])
        if default is None and value is not None and built is not None:
            default = plain(getattr(built, key, None))
        if isinstance(default, tuple) and isinstance(value, tuple):
            value = tuple(type(d)(v) for d, v in zip(default, value))
        if value != default:
            found.append(f"{key}: the config says {values[key]!r}, the code {parameter.default!r}")
    return found


COMPONENT_OPTIONS = [(group, option) for group, option in OPTIONS if group in COMPONENT_GROUPS]


def test_every_component_group_has_options():
    assert {group for group, _ in COMPONENT_OPTIONS} == set(COMPONENT_GROUPS)


@pytest.mark.parametrize("group,option", COMPONENT_OPTIONS)
def test_a_components_config_restates_its_defaults(group, option):
    """An option that is a variant of another (``consensus=r``: ``defaults: [arc]``) sets its
    own keys on purpose; the keys it inherits are compared."""
    from omegaconf import OmegaConf

    cfg = OmegaConf.to_container(revlight.compose([f"{group}={option}"])[group], resolve=False)
    path = next(root / group / f"{option}.yaml" for root in ROOTS
                if (root / group / f"{option}.yaml").exists())
    own = OmegaConf.to_container(OmegaConf.load(path))
    if "defaults" in own:
        for key in set(own) - {"defaults", "name"}:
            cfg.pop(key, None)
    name = cfg.pop("name")
    factory = registry(group).describe(name).load()
    built = None
    if group == "backbone":  # its loss_weights default (None) means the network's own
        built = factory()
    assert differences(cfg, factory, built) == [], path


@pytest.mark.parametrize("task", sorted(TASK_MODULES))
def test_a_training_tasks_config_restates_its_modules_defaults(task):
    from omegaconf import OmegaConf

    cfg = OmegaConf.to_container(revlight.compose([f"task={task}"]).task, resolve=False)
    assert differences(cfg, TASK_MODULES[task]) == [], f"conf/task/{task}.yaml"


def test_a_drifted_default_is_found():
    """The comparison itself: a value, a dataset fallback and a list that differ are named."""
    def factory(a: int = 1, b: int = 192, c: tuple = (0.5, 1.0), d: str = "x") -> None:
        pass

    found = differences({"a": 2, "b": "${oc.select:data.max_disp,64}", "c": [0.5, 2.0],
                         "d": "x"}, factory)
    assert [line.split(":")[0] for line in found] == ["a", "b", "c"]
    assert differences({"a": 1, "b": "${oc.select:data.max_disp,192}", "c": [0.5, 1]},
                       factory) == []


def test_the_data_facts_have_one_default():
    """The facts a ``data`` config sets (``max_disp``, ...) default to ``StereoDataset``'s, in
    conf/base/data.yaml and in every component's lookup of them (``${oc.select:data.K,X}``)."""
    import yaml
    from omegaconf import OmegaConf

    from revlight.data.datasets.base import StereoDataset

    base = OmegaConf.to_container(OmegaConf.load(CONF / "base" / "data.yaml"))
    for key in StereoDataset.FACTS:
        assert base.get(key) == getattr(StereoDataset, key), key
    lookup = re.compile(r"\$\{oc\.select:data\.(" + "|".join(StereoDataset.FACTS)
                        + r"),([^}]*)\}")
    found = 0
    for root in ROOTS:
        for path in root.rglob("*.yaml"):
            for key, fallback in lookup.findall(path.read_text()):
                found += 1
                assert plain(yaml.safe_load(fallback)) == getattr(StereoDataset, key), (
                    f"{path}: data.{key} falls back on {fallback}, the dataset's default is "
                    f"{getattr(StereoDataset, key)}")
    assert found >= 5  # the matchers' and backbones' max_disp
