# @package _global_
# Table 3, Stereodepth trained on MCN-SGM/L-R proxies.
defaults:
  - /base/experiment
  - /recipe/mcn_sgml_r
  - override /backbone: stereodepth
experiment_name: stereodepth_mcn_sgml_r
