# @package _global_
# Table 3, iResNet trained on MCN-SGM/L-ARC proxies.
defaults:
  - /base/experiment
  - /recipe/mcn_sgml
  - override /backbone: iresnet
experiment_name: iresnet_mcn_sgml
