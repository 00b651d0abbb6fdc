# @package _global_
# Table 3, GWCNet trained on MCN-SGM/L-ARC proxies.
defaults:
  - /base/experiment
  - /recipe/mcn_sgml
  - override /backbone: gwcnet
experiment_name: gwcnet_mcn_sgml
