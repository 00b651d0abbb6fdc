# @package _global_
# Table 3, Stereodepth trained on BM/W proxies.
defaults:
  - /base/experiment
  - /recipe/bmw
  - override /backbone: stereodepth
experiment_name: stereodepth_bmw
