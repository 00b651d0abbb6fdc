# @package _global_
# Table 3, iResNet trained on BM/W proxies.
defaults:
  - /base/experiment
  - /recipe/bmw
  - override /backbone: iresnet
experiment_name: iresnet_bmw
