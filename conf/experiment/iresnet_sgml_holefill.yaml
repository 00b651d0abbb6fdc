# @package _global_
# Table 3, iResNet trained on SGM/L proxies with hole filling.
defaults:
  - /base/experiment
  - /recipe/sgml_holefill
  - override /backbone: iresnet
experiment_name: iresnet_sgml_holefill
