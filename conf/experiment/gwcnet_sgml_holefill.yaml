# @package _global_
# Table 3, GWCNet trained on SGM/L proxies with hole filling.
defaults:
  - /base/experiment
  - override /backbone: gwcnet
  - override /matcher: sgm
  - override /filter: lrc
experiment_name: gwcnet_sgml_holefill
task:
  stages: [proxies, train_stereo, evaluate]
  supervision: proxies
proxy:
  holefill: true  # dense proxies
