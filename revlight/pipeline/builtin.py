"""The built-in stages, registered in the ``stage`` registry (``revlight.catalog``).

Proxies -> MCN -> consensus -> stereo network -> evaluation on the training data, and the
test data's proxies and consensus (Table 1's protocol: the MCN trained on the training data
labels frames it never saw, which are scored against their ground truth).
"""

from __future__ import annotations

from revlight.pipeline.contract import Choice, Input, Labels, Output, Setting, Stage, Supervised

PROXIES = Stage(
    task="proxies",
    order=10,
    reads=("data", "proxy", "seed"),
    outputs=(Output("proxies"), Output("proxies_right", switch="task.right"),
             Output("metrics.json")),
    train_frames=True,
    scored="proxies (training split)",
    labels=Labels("proxies", "proxies", "proxies_right"),
)

TRAIN_MCN = Stage(
    task="train_mcn",
    order=20,
    reads=("data", "completion", "trainer", "seed"),
    inputs=(Input("proxies", "proxies", "proxies"),
            # the authors' right-view samples learn from the right-view proxies
            Input("task.proxies_right", "proxies", "proxies_right",
                  when=Setting("task.views", "authors"))),
    outputs=(Output("checkpoints/last.ckpt"),),
    train_frames=True,
)

DISTILL = Stage(
    task="distill",
    order=30,
    reads=("data", "consensus", "seed"),
    inputs=(Input("proxies", "proxies", "proxies"),
            Input("ckpt", "train_mcn", "checkpoints/last.ckpt"),
            # the right view's consensus, where a later stage reads it, from its proxies
            Input("task.proxies_right", "proxies", "proxies_right",
                  when=Setting("task.right", True))),
    outputs=(Output("consensus"), Output("consensus_right", switch="task.right"),
             Output("variance"), Output("metrics.json")),
    train_frames=True,
    scored="consensus (training split)",
    labels=Labels("consensus", "consensus", "consensus_right"),
)

TRAIN_STEREO = Stage(
    task="train_stereo",
    order=40,
    reads=("data", "backbone", "loss", "trainer", "seed"),
    # sources without files: the proxy group's option of that name computes them per batch,
    # the loss group's photo needs none
    choices=(Choice("proxy", "lidar", when=Supervised("lidar")),
             Choice("proxy", "lidar_filtered", when=Supervised("lidar_filtered")),
             Choice("proxy", "gt", when=Supervised("gt")),
             Choice("loss", "photo", when=Supervised("photo"))),
    outputs=(Output("checkpoints/last.ckpt"),),
    train_frames=True,
    learns=True,
)

# Table 1: the proxies and the consensus of the test data, scored against its ground truth
TEST_PROXIES = Stage(
    task="proxies",
    order=50,
    reads=("data", "proxy", "seed"),
    outputs=(Output("proxies"), Output("metrics.json")),
    data_from="test_data",
    scored="proxies (test data)",
    needs_gt=True,
)

TEST_DISTILL = Stage(
    task="distill",
    order=60,
    reads=("data", "consensus", "seed"),
    inputs=(Input("proxies", "test_proxies", "proxies"),
            Input("ckpt", "train_mcn", "checkpoints/last.ckpt")),
    outputs=(Output("consensus"), Output("variance"), Output("metrics.json")),
    data_from="test_data",
    scored="consensus (test data)",
    needs_gt=True,
)

EVALUATE = Stage(
    task="evaluate",
    order=70,
    reads=("data",),
    inputs=(Input("ckpt", "train_stereo", "checkpoints/last.ckpt"),),
    outputs=(Output("metrics.json"), Output("metrics.md"), Output("predictions")),
    clears=("predictions",),
    data_from="test_data",
    scored="stereo network (evaluation split)",
)
