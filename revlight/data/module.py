"""The LightningDataModule built from the ``data`` config."""

from __future__ import annotations

from typing import Any

import lightning as L
from omegaconf import DictConfig, OmegaConf
from torch.utils.data import DataLoader, Dataset

from revlight.data.augment import Augment
from revlight.registry import build

#: Keys of a ``data`` config that configure the data module, not the dataset: how the
#: trainings load it (``loader``: :class:`StereoDataModule`'s batch, workers, crop and
#: augmentation) and the split they validate on (``val_split``). Every other key is the
#: dataset's: an argument of its class, or one of its facts (``StereoDataset.FACTS``:
#: ``max_disp``, ``depth_baseline``, ``mcn_size``, ``scale``), which :func:`dataset_from_config`
#: sets on the dataset it builds. The pipeline's training lengths are the ``schedule``
#: group's, beside ``data``.
DATA_MODULE_KEYS = ("loader", "val_split")


def dataset_arguments(data_cfg: Any) -> tuple[str, dict[str, Any], dict[str, Any]]:
    """A ``data`` config split into (the dataset's registered name, its class's arguments,
    its facts); the data module's keys (:data:`DATA_MODULE_KEYS`) left out."""
    from revlight.data.datasets.base import StereoDataset

    params = (
        OmegaConf.to_container(data_cfg, resolve=True)
        if isinstance(data_cfg, DictConfig) else dict(data_cfg)
    )
    for key in DATA_MODULE_KEYS:
        params.pop(key, None)
    facts = {key: params.pop(key) for key in StereoDataset.FACTS if key in params}
    return params.pop("name"), params, facts


def dataset_from_config(data_cfg: Any, **overrides: Any) -> Dataset:
    """Build the dataset a ``data`` config names, with ``overrides`` (``split=...``), and set
    the config's facts on it (``dataset.max_disp``, ...)."""
    name, params, facts = dataset_arguments(data_cfg)
    params.update(overrides)
    dataset = build("dataset", name, **params)
    for key, value in facts.items():
        setattr(dataset, key, value)
    return dataset


def collate(samples: list[dict[str, Any]]) -> dict[str, Any]:
    """The default collate, after a check that the frames have one size: frames of several
    sizes (a dataset without a training crop) cannot share a batch.

    Raises:
        ValueError: naming two frames of different sizes and the ways on.
    """
    from torch.utils.data import default_collate

    sizes = [tuple(s["left"].shape[-2:]) for s in samples]
    if len(set(sizes)) > 1:
        other = next(i for i, size in enumerate(sizes) if size != sizes[0])
        name = lambda i: samples[i]["meta"]["id"]  # noqa: E731
        raise ValueError(f"frames {name(0)} ({sizes[0][1]}x{sizes[0][0]}) and {name(other)} "
                         f"({sizes[other][1]}x{sizes[other][0]}) differ in size and cannot "
                         "share a batch: set a training crop (task.crop=[H,W] or "
                         "data.loader.crop) or a batch of one (task.batch_size=1)")
    return default_collate(samples)


class Augmented(Dataset):
    """A dataset whose samples pass through an augmentation."""

    def __init__(self, dataset: Dataset, augment: Augment) -> None:
        self.dataset, self.augment = dataset, augment

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, index: int) -> dict[str, Any]:
        return self.augment(self.dataset[index])


class StereoDataModule(L.LightningDataModule):
    """Train / val / test / predict loaders over one dataset config.

    Training reads ``data.split`` with random crops, colour augmentation and the flip rule;
    validation reads ``data.val_split`` (none when null) and testing and prediction read
    ``data.split`` whole, one frame per batch (frames may differ in size).

    Args:
        data: the ``data`` config node (``name``, dataset arguments, ``loader``).
        flip: the flip rule of the model trained on it: ``mono``, ``stereo`` or ``none``.
        proxies, proxies_right: proxy folders added to the training samples.
        batch_size, num_workers, crop, flip_p, colour_p: override ``data.loader``.
    """

    def __init__(
        self,
        data: Any,
        flip: str = "none",
        proxies: str | None = None,
        proxies_right: str | None = None,
        **loader: Any,
    ) -> None:
        super().__init__()
        self.data_cfg = data
        settings = dict(OmegaConf.to_container(data.get("loader") or {}, resolve=True)
                        if isinstance(data, DictConfig) else data.get("loader") or {})
        settings.update({k: v for k, v in loader.items() if v is not None})
        self.batch_size = int(settings.pop("batch_size", 2))
        self.num_workers = int(settings.pop("num_workers", 0))
        crop = settings.pop("crop", None)
        self.augment = Augment(crop=tuple(crop) if crop else None, flip=flip, **settings)
        self.proxies, self.proxies_right = proxies, proxies_right
        self.val_split = data.get("val_split")
        self.train_set: Dataset | None = None
        self.val_set: Dataset | None = None
        self.test_set: Dataset | None = None

    def setup(self, stage: str | None = None) -> None:
        if stage in (None, "fit") and self.train_set is None:
            labels = {"proxies": self.proxies, "proxies_right": self.proxies_right}
            base = dataset_from_config(self.data_cfg, **{k: v for k, v in labels.items() if v})
            base.check_proxies()  # before the first step, not when a frame is reached
            self.train_set = Augmented(base, self.augment)
            if self.val_split is not None:
                self.val_set = dataset_from_config(self.data_cfg, split=self.val_split)
        if stage in (None, "test", "predict", "validate") and self.test_set is None:
            self.test_set = dataset_from_config(self.data_cfg)

    def _loader(self, dataset: Dataset, batch_size: int, shuffle: bool) -> DataLoader:
        return DataLoader(
            dataset, batch_size=batch_size, shuffle=shuffle, num_workers=self.num_workers,
            persistent_workers=self.num_workers > 0, drop_last=shuffle, collate_fn=collate,
        )

    def train_dataloader(self) -> DataLoader:
        return self._loader(self.train_set, self.batch_size, shuffle=True)

    def val_dataloader(self) -> DataLoader | list:
        return self._loader(self.val_set, 1, shuffle=False) if self.val_set is not None else []

    def test_dataloader(self) -> DataLoader:
        return self._loader(self.test_set, 1, shuffle=False)

    def predict_dataloader(self) -> DataLoader:
        return self._loader(self.test_set, 1, shuffle=False)
