# @package _global_
# Table 3, PSMNet trained on SGM/L proxies with hole filling.
defaults:
  - /base/experiment
  - /recipe/sgml_holefill
  - override /backbone: psmnet
experiment_name: psmnet_sgml_holefill
