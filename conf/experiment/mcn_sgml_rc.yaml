# @package _global_
# Table 1, MCN-SGM/L-RC: random sampling and consensus (RC).
defaults:
  - /base/experiment
  - override /matcher: sgm
  - override /filter: lrc
  - override /consensus: rc
experiment_name: mcn_sgml_rc
task:
  stages: [proxies, train_mcn, distill]
consensus:
  p: 0.005  # 1/200 input points for SGM/L proxies
