# @package _global_
# Table 3, iResNet trained on MCN-SGM/L-R proxies.
defaults:
  - /base/experiment
  - /recipe/mcn_sgml_r
  - override /backbone: iresnet
experiment_name: iresnet_mcn_sgml_r
