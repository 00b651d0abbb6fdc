# @package _global_
# Table 1, MCN-BM/W: plain MCN: trained and run on all of D', one inference.
defaults:
  - override /task: pipeline
  - override /matcher: bm
  - override /filter: wild
  - override /consensus: plain
experiment_name: mcn_bmw
task:
  stages: [proxies, train_mcn, distill]
hydra:
  run:
    dir: outputs/experiments/${experiment_name}  # fixed: a rerun reuses the finished stages
