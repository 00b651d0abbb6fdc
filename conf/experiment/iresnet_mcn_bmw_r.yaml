# @package _global_
# Table 3, iResNet trained on MCN-BM/W-R proxies.
defaults:
  - /base/experiment
  - override /backbone: iresnet
  - override /matcher: bm
  - override /filter: wild
  - override /consensus: r
experiment_name: iresnet_mcn_bmw_r
task:
  stages: [proxies, train_mcn, distill, train_stereo, evaluate]
  supervision: consensus
