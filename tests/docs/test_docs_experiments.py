"""docs/experiments.md's table is the one the configs give, and every experiment is a recipe
and a backbone, or a variant of another experiment."""

from __future__ import annotations

from pathlib import Path

import pytest

from revlight import experiments

ROOT = Path(__file__).resolve().parents[2]


def test_the_experiment_table_is_the_configs():
    page = (ROOT / "docs" / "experiments.md").read_text()
    generated = experiments.table()
    assert experiments.replace_table(page, generated) == page, (
        "docs/experiments.md is stale: run python -m revlight.experiments docs/experiments.md")


def test_every_experiment_is_a_recipe_and_a_backbone_or_a_variant():
    """No experiment writes its matcher, filter, consensus or supervision itself: its recipe
    does, once for every backbone."""
    for path in sorted(experiments.EXPERIMENTS.glob("*.yaml")):
        text = path.read_text()
        assert f"experiment_name: {path.stem}\n" in text, path
        if experiments._parent(text) is not None:
            continue
        assert "/recipe/" in text, path
        for key in ("override /matcher", "override /filter", "supervision:", "matcher:"):
            assert key not in text, (path, key)


def test_a_malformed_comment_is_named(tmp_path):
    (tmp_path / "odd.yaml").write_text("# @package _global_\n# An experiment.\n")
    with pytest.raises(ValueError, match="odd.yaml: the first comment line"):
        experiments.experiments(tmp_path)


def test_replace_table_needs_the_header():
    with pytest.raises(ValueError, match="no experiment table"):
        experiments.replace_table("# Experiments\n\nno table\n", experiments.HEADER)
