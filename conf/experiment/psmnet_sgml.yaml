# @package _global_
# Table 3, PSMNet trained on SGM/L proxies. Paper (KITTI 2015): D1-all 5.61%.
defaults:
  - /base/experiment
  - /recipe/sgml
  - override /backbone: psmnet
experiment_name: psmnet_sgml
