# @package _global_
# Table 3, iResNet trained on MCN-BM/W-ARC proxies (the paper's method).
defaults:
  - /base/experiment
  - /recipe/mcn_bmw
  - override /backbone: iresnet
experiment_name: iresnet_mcn_bmw
