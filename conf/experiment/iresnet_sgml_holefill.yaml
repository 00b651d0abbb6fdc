# @package _global_
# Table 3, iResNet trained on SGM/L proxies with hole filling.
defaults:
  - /base/experiment
  - override /backbone: iresnet
  - override /matcher: sgm
  - override /filter: lrc
experiment_name: iresnet_sgml_holefill
task:
  stages: [proxies, train_stereo, evaluate]
  supervision: proxies
proxy:
  holefill: true  # dense proxies
