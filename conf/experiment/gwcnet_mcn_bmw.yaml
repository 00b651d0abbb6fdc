# @package _global_
# Table 3, GWCNet trained on MCN-BM/W-ARC proxies (the paper's method).
defaults:
  - /base/experiment
  - override /backbone: gwcnet
  - override /matcher: bm
  - override /filter: wild
  - override /consensus: arc
experiment_name: gwcnet_mcn_bmw
task:
  stages: [proxies, train_mcn, distill, train_stereo, evaluate]
  supervision: consensus
