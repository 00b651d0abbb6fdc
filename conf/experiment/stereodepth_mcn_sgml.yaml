# @package _global_
# Table 3, Stereodepth trained on MCN-SGM/L-ARC proxies.
defaults:
  - /base/experiment
  - /recipe/mcn_sgml
  - override /backbone: stereodepth
experiment_name: stereodepth_mcn_sgml
