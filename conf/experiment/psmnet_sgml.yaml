# @package _global_
# Table 3, PSMNet trained on SGM/L proxies. Paper (KITTI 2015): D1-all 5.61%.
defaults:
  - /base/experiment
  - override /backbone: psmnet
  - override /matcher: sgm
  - override /filter: lrc
experiment_name: psmnet_sgml
task:
  stages: [proxies, train_stereo, evaluate]
  supervision: proxies
