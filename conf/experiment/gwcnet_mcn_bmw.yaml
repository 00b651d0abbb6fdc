# @package _global_
# Table 3, GWCNet trained on MCN-BM/W-ARC proxies (the paper's method).
defaults:
  - /base/experiment
  - /recipe/mcn_bmw
  - override /backbone: gwcnet
experiment_name: gwcnet_mcn_bmw
