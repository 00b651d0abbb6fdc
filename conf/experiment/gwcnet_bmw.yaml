# @package _global_
# Table 3, GWCNet trained on BM/W proxies.
defaults:
  - /base/experiment
  - override /backbone: gwcnet
  - override /matcher: bm
  - override /filter: wild
experiment_name: gwcnet_bmw
task:
  stages: [proxies, train_stereo, evaluate]
  supervision: proxies
