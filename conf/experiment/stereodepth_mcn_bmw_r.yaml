# @package _global_
# Table 3, Stereodepth trained on MCN-BM/W-R proxies.
defaults:
  - /base/experiment
  - override /backbone: stereodepth
  - override /matcher: bm
  - override /filter: wild
  - override /consensus: r
experiment_name: stereodepth_mcn_bmw_r
task:
  stages: [proxies, train_mcn, distill, train_stereo, evaluate]
  supervision: consensus
