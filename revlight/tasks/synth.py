"""``task=synth``: write the embedded synthetic dataset under ``data.root``."""

from __future__ import annotations

from typing import Any

from revlight.data.io import DataError


def synth(cfg: Any) -> str:
    """Generate (or complete) the synthetic dataset that ``data=synth`` describes."""
    from revlight.data.synth import write_synth

    if cfg.data is None or cfg.data.name != "synth":
        raise DataError(".", "task=synth writes data=synth (got data="
                             f"{None if cfg.data is None else cfg.data.name})")
    d = cfg.data
    root = write_synth(d.root, n_train=d.n_train, n_test=d.n_test, seed=d.seed,
                       height=d.height, width=d.width, overwrite=bool(cfg.task.overwrite),
                       textures=d.textures)
    print(f"synthetic dataset: {root} ({d.n_train} training, {d.n_test} testing frames, "
          f"{d.height}x{d.width})")
    return str(root)
