# @package _global_
# Table 3, GWCNet trained on MCN-BM/W-R proxies.
defaults:
  - override /task: pipeline
  - override /backbone: gwcnet
  - override /matcher: bm
  - override /filter: wild
  - override /consensus: r
experiment_name: gwcnet_mcn_bmw_r
task:
  stages: [proxies, train_mcn, distill, train_stereo, evaluate]
  supervision: consensus
hydra:
  run:
    dir: outputs/experiments/${experiment_name}  # fixed: a rerun reuses the finished stages
