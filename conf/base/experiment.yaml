# @package _global_
# What every experiment shares (conf/experiment/<name>.yaml lists this first, then its recipe:
# the components it overrides, task.stages, task.supervision, experiment_name).
defaults:
  - override /task: pipeline  # an experiment runs the pipeline (task=... on the command line still wins)

hydra:
  run:
    dir: ${revlight.run_dir:${task.name},${hydra.overrides.task},outputs/experiments/${experiment_name}}  # fixed (output_dir=X when given): a rerun reuses the finished stages
