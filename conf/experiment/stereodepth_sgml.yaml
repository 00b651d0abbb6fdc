# @package _global_
# Table 3, Stereodepth trained on SGM/L proxies.
defaults:
  - /base/experiment
  - override /backbone: stereodepth
  - override /matcher: sgm
  - override /filter: lrc
experiment_name: stereodepth_sgml
task:
  stages: [proxies, train_stereo, evaluate]
  supervision: proxies
