# @package _global_
# Table 3, Stereodepth trained on MCN-SGM/L-ARC proxies.
defaults:
  - override /task: pipeline
  - override /backbone: stereodepth
  - override /matcher: sgm
  - override /filter: lrc
  - override /consensus: arc
experiment_name: stereodepth_mcn_sgml
task:
  stages: [proxies, train_mcn, distill, train_stereo, evaluate]
  supervision: consensus
consensus:
  p: 0.005  # 1/200 input points for SGM/L proxies
hydra:
  run:
    dir: outputs/experiments/${experiment_name}  # fixed: a rerun reuses the finished stages
