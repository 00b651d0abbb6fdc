# @package _global_
# Table 3, PSMNet trained on MCN-SGM/L-ARC proxies.
defaults:
  - /base/experiment
  - override /backbone: psmnet
  - override /matcher: sgm
  - override /filter: lrc
  - override /consensus: arc
experiment_name: psmnet_mcn_sgml
task:
  stages: [proxies, train_mcn, distill, train_stereo, evaluate]
  supervision: consensus
consensus:
  p: 0.005  # 1/200 input points for SGM/L proxies
