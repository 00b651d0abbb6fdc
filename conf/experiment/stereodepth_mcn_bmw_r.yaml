# @package _global_
# Table 3, Stereodepth trained on MCN-BM/W-R proxies.
defaults:
  - /base/experiment
  - /recipe/mcn_bmw_r
  - override /backbone: stereodepth
experiment_name: stereodepth_mcn_bmw_r
