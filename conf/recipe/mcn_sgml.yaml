# @package _global_
# MCN-SGM/L-ARC: the MCN trained on SGM/L proxies, the consensus of its inferences trains the stereo network.
defaults:
  - sgml
  - override /consensus: arc
task:
  stages: [proxies, train_mcn, distill, train_stereo, evaluate]
  supervision: consensus
consensus:
  p: 0.005  # 1/200 input points for SGM/L proxies
