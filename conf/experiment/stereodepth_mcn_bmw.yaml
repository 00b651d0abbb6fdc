# @package _global_
# Table 3, Stereodepth trained on MCN-BM/W-ARC proxies (the paper's method). Paper (KITTI 2015): D1-all 4.39%.
defaults:
  - /base/experiment
  - /recipe/mcn_bmw
  - override /backbone: stereodepth
experiment_name: stereodepth_mcn_bmw
