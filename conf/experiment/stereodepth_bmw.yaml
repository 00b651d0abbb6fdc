# @package _global_
# Table 3, Stereodepth trained on BM/W proxies.
defaults:
  - override /task: pipeline
  - override /backbone: stereodepth
  - override /matcher: bm
  - override /filter: wild
experiment_name: stereodepth_bmw
task:
  stages: [proxies, train_stereo, evaluate]
  supervision: proxies
hydra:
  run:
    dir: outputs/experiments/${experiment_name}  # fixed: a rerun reuses the finished stages
