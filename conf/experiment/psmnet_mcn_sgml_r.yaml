# @package _global_
# Table 3, PSMNet trained on MCN-SGM/L-R proxies.
defaults:
  - /base/experiment
  - /recipe/mcn_sgml_r
  - override /backbone: psmnet
experiment_name: psmnet_mcn_sgml_r
