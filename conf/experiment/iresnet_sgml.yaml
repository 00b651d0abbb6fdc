# @package _global_
# Table 3, iResNet trained on SGM/L proxies.
defaults:
  - /base/experiment
  - /recipe/sgml
  - override /backbone: iresnet
experiment_name: iresnet_sgml
