# @package _global_
# Table 3, Stereodepth trained on MCN-BM/W-ARC proxies (the paper's method). Paper (KITTI 2015): D1-all 4.39%.
defaults:
  - /base/experiment
  - override /backbone: stereodepth
  - override /matcher: bm
  - override /filter: wild
  - override /consensus: arc
experiment_name: stereodepth_mcn_bmw
task:
  stages: [proxies, train_mcn, distill, train_stereo, evaluate]
  supervision: consensus
