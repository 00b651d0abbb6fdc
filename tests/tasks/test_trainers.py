"""Every Lightning Trainer keyword passes through the trainer config (revlight/tasks/trainers.py,
conf/trainer/default.yaml)."""

from __future__ import annotations

import inspect

import lightning as L
import pytest

import revlight
from revlight.tasks import trainers

#: What revlight passes itself: the logger group, output_dir and the callbacks group.
MANAGED = {"self", "logger", "default_root_dir"}
KEYWORDS = sorted(set(inspect.signature(L.Trainer.__init__).parameters) - MANAGED)

#: A value other than Lightning's default for each keyword, as typed on the command line.
VALUES = {
    "accelerator": ("cpu", "cpu"), "strategy": ("ddp", "ddp"), "devices": ("2", 2),
    "num_nodes": ("2", 2), "precision": ("bf16-mixed", "bf16-mixed"),
    "fast_dev_run": ("true", True), "max_epochs": ("3", 3), "min_epochs": ("2", 2),
    "max_steps": ("7", 7), "min_steps": ("5", 5), "max_time": ("'00:01:00:00'", "00:01:00:00"),
    "limit_train_batches": ("0.5", 0.5), "limit_val_batches": ("3", 3),
    "limit_test_batches": ("0.25", 0.25), "limit_predict_batches": ("4", 4),
    "overfit_batches": ("2", 2), "val_check_interval": ("0.5", 0.5),
    "check_val_every_n_epoch": ("2", 2), "num_sanity_val_steps": ("0", 0),
    "log_every_n_steps": ("1", 1), "enable_checkpointing": ("false", False),
    "enable_progress_bar": ("false", False), "enable_model_summary": ("true", True),
    "accumulate_grad_batches": ("2", 2), "gradient_clip_val": ("0.5", 0.5),
    "gradient_clip_algorithm": ("value", "value"), "deterministic": ("true", True),
    "benchmark": ("true", True), "inference_mode": ("false", False),
    "use_distributed_sampler": ("false", False), "profiler": ("simple", "simple"),
    "detect_anomaly": ("true", True), "barebones": ("true", True),
    "sync_batchnorm": ("true", True), "reload_dataloaders_every_n_epochs": ("2", 2),
    "enable_autolog_hparams": ("false", False), "model_registry": ("mine", "mine"),
    "callbacks": ("[]", None), "plugins": ("[]", None),  # lists revlight extends
}


def test_the_trainer_config_lists_every_trainer_keyword():
    cfg = revlight.compose(["output_dir=unused"])
    assert sorted(cfg.trainer) == KEYWORDS, (
        "conf/trainer/default.yaml and lightning.Trainer's keywords differ: list the new ones "
        "(null: Lightning's default)")
    assert set(VALUES) == set(KEYWORDS)


@pytest.mark.parametrize("keyword", KEYWORDS)
def test_every_trainer_keyword_reaches_the_trainer(keyword, tmp_path, monkeypatch):
    typed, expected = VALUES[keyword]
    seen: dict = {}

    class Recorder:
        def __init__(self, **kwargs):
            seen.update(kwargs)

    monkeypatch.setattr(L, "Trainer", Recorder)
    cfg = revlight.compose([f"trainer.{keyword}={typed}", f"output_dir={tmp_path}",
                            "logger=none"])
    trainers.build_trainer(cfg, tmp_path, checkpoint_every=10)
    if keyword in ("callbacks", "plugins"):
        assert isinstance(seen[keyword], list) and seen[keyword]  # revlight's own, plus none
    else:
        assert seen[keyword] == expected
    untouched = {k for k in KEYWORDS if cfg.trainer[k] is None and k != keyword}
    assert not untouched & (set(seen) - {"enable_checkpointing", "enable_model_summary",
                                         "callbacks", "plugins"})  # null: Lightning's default


def test_trainer_keywords_take_effect_in_a_real_trainer(tmp_path):
    cfg = revlight.compose(["trainer.accumulate_grad_batches=2", "trainer.num_sanity_val_steps=0",
                            "trainer.limit_train_batches=3", "trainer.accelerator=cpu",
                            f"output_dir={tmp_path}", "logger=none"])
    trainer = trainers.build_trainer(cfg, tmp_path, checkpoint_every=10)
    assert trainer.accumulate_grad_batches == 2 and trainer.num_sanity_val_steps == 0
    assert trainer.limit_train_batches == 3


def test_a_gpu_trainer_without_cuda_is_one_line_saying_what_to_type(monkeypatch, tmp_path):
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    cfg = revlight.compose(["trainer=gpu", f"output_dir={tmp_path}", "logger=none"])
    with pytest.raises(ValueError, match=r"trainer.accelerator=gpu needs a CUDA GPU, and torch .* "
                                         r"use trainer=cpu \(or trainer.accelerator=auto\)"):
        trainers.build_trainer(cfg, tmp_path, checkpoint_every=10)
