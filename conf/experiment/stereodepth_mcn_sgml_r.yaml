# @package _global_
# Table 3, Stereodepth trained on MCN-SGM/L-R proxies.
defaults:
  - /base/experiment
  - override /backbone: stereodepth
  - override /matcher: sgm
  - override /filter: lrc
  - override /consensus: r
experiment_name: stereodepth_mcn_sgml_r
task:
  stages: [proxies, train_mcn, distill, train_stereo, evaluate]
  supervision: consensus
consensus:
  p: 0.005  # 1/200 input points for SGM/L proxies
