"""Crops, colour and the two flip rules, and the DataModule that applies them."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from revlight.data import io
from revlight.data.augment import Augment, flip_mono, flip_stereo, random_crop
from revlight.data.batch import check_batch
from revlight.data.module import StereoDataModule


def sample(height=6, width=10, with_right=True):
    x = torch.arange(width, dtype=torch.float32).expand(height, width)
    y = torch.arange(height, dtype=torch.float32)[:, None].expand(height, width)
    s = {
        "left": torch.stack([x / width, y / height, torch.full_like(x, 0.2)]),
        "right": torch.stack([x / width, y / height, torch.full_like(x, 0.7)]),
        "gt": (x + 1)[None].clone(), "proxy": (x + 1)[None].clone(),
        "obj": (x > 4)[None].clone(),
        "meta": {"id": "s", "dataset": "t", "split": "x", "focal": 1.0, "baseline": 1.0,
                 "height": height, "width": width},
    }
    if with_right:
        s["proxy_right"] = (100 + x)[None].clone()
    return s


def test_random_crop_cuts_every_map_at_the_same_place():
    g = torch.Generator().manual_seed(3)
    crops = [random_crop(sample(), (4, 5), g) for _ in range(10)]
    for c in crops:
        assert c["left"].shape == (3, 4, 5) and c["gt"].shape == (1, 4, 5)
        x0 = int(c["gt"][0, 0, 0].item()) - 1  # gt holds x + 1
        y0 = int(round(c["left"][1, 0, 0].item() * 6))
        assert torch.equal(c["gt"][0, 0], torch.arange(x0 + 1, x0 + 6, dtype=torch.float32))
        assert torch.equal(c["obj"][0, 0], torch.arange(x0, x0 + 5) > 4)
        assert c["left"][1, 0, 0].item() == pytest.approx(y0 / 6)
    assert len({int(c["gt"][0, 0, 0]) for c in crops}) > 1  # really random
    with pytest.raises(ValueError, match=r"sample 's' is 6x10, smaller than the crop 8x5"):
        random_crop(sample(), (8, 5))


def test_mono_flip_mirrors_without_swapping():
    s = sample()
    f = flip_mono(s)
    assert torch.equal(f["left"], s["left"].flip(-1))  # still the left image
    assert torch.equal(f["right"], s["right"].flip(-1))
    assert torch.equal(f["proxy"], s["proxy"].flip(-1)) and torch.equal(f["gt"], s["gt"].flip(-1))


def test_stereo_flip_swaps_views_and_labels():
    s = sample()
    f = flip_stereo(s)
    assert torch.equal(f["left"], s["right"].flip(-1))
    assert torch.equal(f["right"], s["left"].flip(-1))
    assert torch.equal(f["proxy"], s["proxy_right"].flip(-1))
    assert torch.equal(f["proxy_right"], s["proxy"].flip(-1))
    assert (f["gt"] == 0).all() and not f["obj"].any()  # left-view only: emptied
    # Without a right-view proxy the sample cannot be flipped and is left alone.
    s = sample(with_right=False)
    assert flip_stereo(s) is s


def test_colour_is_shared_by_both_views():
    s = sample()
    s["right"] = s["left"].clone()
    out = Augment(colour_p=1.0, generator=torch.Generator().manual_seed(0)).colour(dict(s))
    assert torch.equal(out["left"], out["right"])
    assert not torch.equal(out["left"], s["left"])
    assert out["left"].min() >= 0 and out["left"].max() <= 1


def test_flip_probability_and_unknown_rule():
    g = torch.Generator().manual_seed(0)
    augment = Augment(flip="mono", flip_p=0.25, colour_p=0.0, generator=g)
    s = sample()
    flipped = sum(not torch.equal(augment(s)["left"], s["left"]) for _ in range(2000))
    assert 0.22 < flipped / 2000 < 0.28
    with pytest.raises(ValueError, match="unknown flip rule 'both'; known: none, mono, stereo"):
        Augment(flip="both")


def test_datamodule_loaders(tmp_path):
    rng = np.random.default_rng(0)
    for i in range(4):
        io.write_image(tmp_path / "left" / f"{i}.png", rng.random((16, 24, 3)))
        io.write_image(tmp_path / "right" / f"{i}.png", rng.random((16, 24, 3)))
        io.write_disparity(tmp_path / "gt" / f"{i}.png", rng.uniform(1, 9, (16, 24)))
        io.write_disparity(tmp_path / "proxies" / f"{i}.png", rng.uniform(1, 9, (16, 24)))
    data = {"name": "folder", "root": str(tmp_path), "gt": "gt", "val_split": "",
            "loader": {"batch_size": 2, "num_workers": 0, "crop": [8, 16], "colour_p": 1.0}}
    module = StereoDataModule(data, flip="mono", proxies=str(tmp_path / "proxies"))
    module.setup("fit")
    batch = next(iter(module.train_dataloader()))
    check_batch(batch)
    assert batch["left"].shape == (2, 3, 8, 16) and batch["proxy"].shape == (2, 1, 8, 16)
    val = next(iter(module.val_dataloader()))
    assert val["left"].shape == (1, 3, 16, 24) and "proxy" not in val
    module.setup("test")
    assert len(module.test_dataloader()) == 4


def test_a_flipped_and_swapped_pair_with_its_right_proxies_is_as_consistent_as_the_pair():
    """The stereo rule on a synthetic frame with exact disparities as proxies: the new left
    view is reconstructed from the new right one by its proxies as well as the pair's left
    view is by its own, while the mirrored pair with unswapped labels is not."""
    from revlight.data.synth import render_frame
    from revlight.losses import photometric

    f = render_frame(11, 64, 128)
    sample = {"left": torch.from_numpy(f["left"]).permute(2, 0, 1),
              "right": torch.from_numpy(f["right"]).permute(2, 0, 1),
              "proxy": torch.from_numpy(f["disp_occ"])[None],
              "proxy_right": torch.from_numpy(f["disp_right"])[None], "meta": {"id": "f"}}

    def error(s):
        return float(photometric(s["left"][None], s["right"][None], s["proxy"][None], -1.0))

    swapped = flip_stereo(sample)
    assert torch.equal(swapped["proxy"], sample["proxy_right"].flip(-1))
    unswapped = flip_mono(sample)  # mirrored, labels of the wrong view
    assert error(swapped) < 1.2 * error(sample)
    assert error(unswapped) > 1.5 * error(swapped)
