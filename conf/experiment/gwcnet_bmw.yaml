# @package _global_
# Table 3, GWCNet trained on BM/W proxies.
defaults:
  - /base/experiment
  - /recipe/bmw
  - override /backbone: gwcnet
experiment_name: gwcnet_bmw
