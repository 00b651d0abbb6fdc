# @package _global_
# Table 3, GWCNet trained on MCN-SGM/L-R proxies.
defaults:
  - /base/experiment
  - /recipe/mcn_sgml_r
  - override /backbone: gwcnet
experiment_name: gwcnet_mcn_sgml_r
