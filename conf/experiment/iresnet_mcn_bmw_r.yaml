# @package _global_
# Table 3, iResNet trained on MCN-BM/W-R proxies.
defaults:
  - /base/experiment
  - /recipe/mcn_bmw_r
  - override /backbone: iresnet
experiment_name: iresnet_mcn_bmw_r
