# @package _global_
# Table 3, PSMNet trained on MCN-SGM/L-ARC proxies.
defaults:
  - /base/experiment
  - /recipe/mcn_sgml
  - override /backbone: psmnet
experiment_name: psmnet_mcn_sgml
