# @package _global_
# Table 3, PSMNet trained on BM/W proxies. Paper (KITTI 2015): D1-all 7.03%.
defaults:
  - /base/experiment
  - override /backbone: psmnet
  - override /matcher: bm
  - override /filter: wild
experiment_name: psmnet_bmw
task:
  stages: [proxies, train_stereo, evaluate]
  supervision: proxies
