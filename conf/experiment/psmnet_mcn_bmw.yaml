# @package _global_
# Table 3, PSMNet trained on MCN-BM/W-ARC proxies (the paper's method). Paper (KITTI 2015): D1-all 3.85%.
defaults:
  - /base/experiment
  - /recipe/mcn_bmw
  - override /backbone: psmnet
experiment_name: psmnet_mcn_bmw
