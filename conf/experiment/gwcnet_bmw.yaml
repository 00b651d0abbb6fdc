# @package _global_
# Table 3, GWCNet trained on BM/W proxies.
defaults:
  - override /task: pipeline
  - override /backbone: gwcnet
  - override /matcher: bm
  - override /filter: wild
experiment_name: gwcnet_bmw
task:
  stages: [proxies, train_stereo, evaluate]
  supervision: proxies
hydra:
  run:
    dir: outputs/experiments/${experiment_name}  # fixed: a rerun reuses the finished stages
