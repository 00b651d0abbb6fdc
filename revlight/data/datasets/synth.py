"""The embedded synthetic dataset: KITTI 2015's layout plus ``lidar_0`` and ``calib``."""

from __future__ import annotations

from pathlib import Path

from revlight.data.datasets.base import existing
from revlight.data.datasets.kitti import KITTI2015


class Synth(KITTI2015):
    """The embedded synthetic dataset (KITTI 2015 layout plus ``lidar_0`` and ``calib``),
    generated under ``root`` the first time it is needed.

    Args:
        root, split, proxies, proxies_right, limit: as for every dataset.
        n_train, n_test: frames of the training and testing splits.
        seed: seed of the scenes.
        height, width: frame size.
        textures: ``mixed`` (the dataset) or ``rich`` (the same scenes with every surface but
            the sky textured; give it its own ``root``).
        generate: generate the dataset when ``root`` lacks it (or holds other parameters).
    """

    name = "synth"

    def __init__(
        self,
        root: str | Path = "data/synth",
        split: str | None = None,
        proxies: str | Path | None = None,
        proxies_right: str | Path | None = None,
        limit: int | None = None,
        n_train: int = 400,
        n_test: int = 40,
        seed: int = 0,
        height: int = 128,
        width: int = 384,
        generate: bool = True,
        textures: str = "mixed",
    ) -> None:
        self.params = dict(n_train=n_train, n_test=n_test, seed=seed, height=height, width=width,
                           textures=textures)
        self.generate = generate
        super().__init__(root, split, proxies, proxies_right, limit)

    def prepare(self) -> None:
        if self.generate:
            from revlight.data.synth import ensure_synth

            ensure_synth(self.root, **self.params)

    def calib_file(self, base: Path, stem: str) -> Path | None:
        return existing(base / "calib" / f"{stem}.txt")
