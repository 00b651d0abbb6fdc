# @package _global_
# Table 3, iResNet trained on MCN-BM/W-ARC proxies (the paper's method).
defaults:
  - /base/experiment
  - override /backbone: iresnet
  - override /matcher: bm
  - override /filter: wild
  - override /consensus: arc
experiment_name: iresnet_mcn_bmw
task:
  stages: [proxies, train_mcn, distill, train_stereo, evaluate]
  supervision: consensus
