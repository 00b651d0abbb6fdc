# @package _global_
# Table 3, GWCNet trained on SGM/L proxies with hole filling.
defaults:
  - /base/experiment
  - /recipe/sgml_holefill
  - override /backbone: gwcnet
experiment_name: gwcnet_sgml_holefill
