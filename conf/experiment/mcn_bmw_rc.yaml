# @package _global_
# Table 1, MCN-BM/W-RC: random sampling and consensus (RC).
defaults:
  - override /task: pipeline
  - override /matcher: bm
  - override /filter: wild
  - override /consensus: rc
experiment_name: mcn_bmw_rc
task:
  stages: [proxies, train_mcn, distill]
hydra:
  run:
    dir: outputs/experiments/${experiment_name}  # fixed: a rerun reuses the finished stages
