# @package _global_
# Table 3, Stereodepth trained on SGM/L proxies.
defaults:
  - /base/experiment
  - /recipe/sgml
  - override /backbone: stereodepth
experiment_name: stereodepth_sgml
