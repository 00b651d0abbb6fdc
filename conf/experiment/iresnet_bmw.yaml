# @package _global_
# Table 3, iResNet trained on BM/W proxies.
defaults:
  - /base/experiment
  - override /backbone: iresnet
  - override /matcher: bm
  - override /filter: wild
experiment_name: iresnet_bmw
task:
  stages: [proxies, train_stereo, evaluate]
  supervision: proxies
