# @package _global_
# Table 3, PSMNet trained on MCN-BM/W-R proxies.
defaults:
  - /base/experiment
  - /recipe/mcn_bmw_r
  - override /backbone: psmnet
experiment_name: psmnet_mcn_bmw_r
