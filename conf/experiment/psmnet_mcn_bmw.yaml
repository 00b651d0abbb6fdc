# @package _global_
# Table 3, PSMNet trained on MCN-BM/W-ARC proxies (the paper's method). Paper (KITTI 2015): D1-all 3.85%.
defaults:
  - /base/experiment
  - override /backbone: psmnet
  - override /matcher: bm
  - override /filter: wild
  - override /consensus: arc
experiment_name: psmnet_mcn_bmw
task:
  stages: [proxies, train_mcn, distill, train_stereo, evaluate]
  supervision: consensus
