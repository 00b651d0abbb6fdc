# @package _global_
# Table 1, MCN-SGM/L: plain MCN: trained and run on all of D', one inference.
defaults:
  - override /task: pipeline
  - override /matcher: sgm
  - override /filter: lrc
  - override /consensus: plain
experiment_name: mcn_sgml
task:
  stages: [proxies, train_mcn, distill]
hydra:
  run:
    dir: outputs/experiments/${experiment_name}  # fixed: a rerun reuses the finished stages
