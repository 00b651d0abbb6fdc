"""The pipeline: the stages an experiment lists (``task=pipeline``), each cached under a key
of its inputs; a stage is a registered kind, so plugins add stages.

Stages, in data-flow order: ``proxies`` -> ``train_mcn`` -> ``distill`` -> ``train_stereo``
-> ``evaluate`` on the training data, and the test data's ``test_proxies`` -> ``test_distill``
(Table 1's protocol: the MCN trained on the training data labels frames it never saw, which
are scored against their ground truth). An experiment lists any subset: Table 1's rows list
``test_proxies`` (BM/W, SGM/L) or ``proxies, train_mcn, test_proxies, test_distill``; Table
3's, the training stages and ``evaluate``. The test data is ``test_data`` (a dataset config,
such as ``kitti2015``), else ``data`` at ``schedule.test_split``.
Each stage is a :class:`Stage` (``contract.py``) registered in the ``stage`` registry
(``revlight/pipeline/builtin.py`` holds the built-ins): the task it runs, its place in the
data flow (``order``), the config keys its cache key hashes, its inputs (which earlier
stage's output feeds which of its config keys, and under which typed condition:
:class:`Supervised`, :class:`Setting`), the config group options it runs with, its outputs,
and the labels it provides as a supervision (``Labels``: ``task.supervision=<name>`` then
feeds them to the learning stage, train_stereo). A plugin adds a stage with
``revlight.register("stage", NAME, Stage(...))`` and its task's ``conf/task/<task>.yaml``
(``docs/plugins.md``). Each stage runs its task on the composed config with

- ``task`` replaced by that task's own settings (``task=<task>`` as Hydra's compose API
  composes it, from revlight's ``conf/task/`` or a plugin's; ``compose.py``),
- the experiment's ``task.settings.<stage>`` merged in (a part of the whole config, such as
  ``{trainer: {max_steps: 800}}`` or ``{data: {split: testing}}``; its ``task`` part sets the
  stage's task settings; the defaults read the ``schedule`` group),
- its inputs wired from the stages before it (``proxies``, ``ckpt``, ``task.proxies_right``),
- ``output_dir`` = ``<cache>/<stage>-<key>``, where ``key`` hashes the parts of the config
  the stage reads and the keys of the stages it reads from, and ``<cache>`` is
  ``task.cache_dir`` (default: the pipeline's ``output_dir``).

Right-view labels are wired as the authors' code trains: an output that a stage writes only
when asked (``proxies_right/`` and ``consensus_right/``, under ``task.right``) is asked for
when a later stage reads it: the MCN's right-view samples (``task.views=authors``) read the
right-view proxies, and the stereo network's flip-and-swap reads the right-view consensus,
which distill computes from the right-view proxies.

Experiments that share a ``task.cache_dir`` share their common stages: ``psmnet_mcn_bmw`` and
``stereodepth_mcn_bmw`` then compute the proxies, the MCN and the consensus once. A stage runs
under an exclusive lock on ``<cache>/.locks/<stage>-<key>``, so parallel jobs of a sweep
(``hydra/launcher=joblib``) that need the same stage wait for the first one and reuse it (the
lock is ``filelock``'s, flock on POSIX: reliable on local disks, not on every network file system). Under
``trainer=ddp`` every rank runs every stage (each task splits its work between them), rank 0
alone takes the locks and writes ``stage.json`` and the results; the other ranks follow the
``stage.json`` files they find. Parallel sweep jobs that each use several processes should
not share a ``task.cache_dir``: a job's other ranks do not wait for its rank 0's lock.

A stage whose folder holds ``stage.json`` with its key is finished and skipped; a changed
setting changes the key of its stage and of every stage after it, which then run in new
folders (older results stay); an interrupted stage reruns in its folder, where its task
resumes (per frame for proxies and distill, from ``last.ckpt`` for training). The final
evaluation's table is printed and written to ``<output_dir>/metrics.json`` and ``.md``, and
``<output_dir>/stages.json`` names each stage's folder.
"""

from revlight.pipeline.compose import compose_option
from revlight.pipeline.contract import (
    CONTRACT,
    Choice,
    Condition,
    Input,
    Labels,
    Output,
    Setting,
    Stage,
    Supervised,
    holds,
)
from revlight.pipeline.wiring import stage_config, stages, supervisions, wire

__all__ = ["CONTRACT", "Choice", "Condition", "Input", "Labels", "Output", "Setting", "Stage",
           "Supervised", "compose_option", "holds", "stage_config", "stages", "supervisions",
           "wire"]
