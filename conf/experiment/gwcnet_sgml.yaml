# @package _global_
# Table 3, GWCNet trained on SGM/L proxies.
defaults:
  - /base/experiment
  - /recipe/sgml
  - override /backbone: gwcnet
experiment_name: gwcnet_sgml
