# @package _global_
# Table 3, Stereodepth trained on BM/W proxies.
defaults:
  - /base/experiment
  - override /backbone: stereodepth
  - override /matcher: bm
  - override /filter: wild
experiment_name: stereodepth_bmw
task:
  stages: [proxies, train_stereo, evaluate]
  supervision: proxies
