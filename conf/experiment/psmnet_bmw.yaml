# @package _global_
# Table 3, PSMNet trained on BM/W proxies. Paper (KITTI 2015): D1-all 7.03%.
defaults:
  - /base/experiment
  - /recipe/bmw
  - override /backbone: psmnet
experiment_name: psmnet_bmw
