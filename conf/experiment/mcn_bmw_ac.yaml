# @package _global_
# Table 1, MCN-BM/W-AC: augmentation and consensus over all of D' (AC).
defaults:
  - override /task: pipeline
  - override /matcher: bm
  - override /filter: wild
  - override /consensus: ac
experiment_name: mcn_bmw_ac
task:
  stages: [proxies, train_mcn, distill]
hydra:
  run:
    dir: outputs/experiments/${experiment_name}  # fixed: a rerun reuses the finished stages
