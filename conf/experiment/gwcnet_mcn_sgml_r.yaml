# @package _global_
# Table 3, GWCNet trained on MCN-SGM/L-R proxies.
defaults:
  - /base/experiment
  - override /backbone: gwcnet
  - override /matcher: sgm
  - override /filter: lrc
  - override /consensus: r
experiment_name: gwcnet_mcn_sgml_r
task:
  stages: [proxies, train_mcn, distill, train_stereo, evaluate]
  supervision: consensus
consensus:
  p: 0.005  # 1/200 input points for SGM/L proxies
