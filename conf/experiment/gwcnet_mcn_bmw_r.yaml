# @package _global_
# Table 3, GWCNet trained on MCN-BM/W-R proxies.
defaults:
  - /base/experiment
  - /recipe/mcn_bmw_r
  - override /backbone: gwcnet
experiment_name: gwcnet_mcn_bmw_r
