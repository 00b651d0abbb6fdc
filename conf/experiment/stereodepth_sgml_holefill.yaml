# @package _global_
# Table 3, Stereodepth trained on SGM/L proxies with hole filling.
defaults:
  - /base/experiment
  - /recipe/sgml_holefill
  - override /backbone: stereodepth
experiment_name: stereodepth_sgml_holefill
