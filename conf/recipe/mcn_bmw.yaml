# @package _global_
# MCN-BM/W-ARC (the paper's method): the MCN trained on BM/W proxies, the consensus of its inferences trains the stereo network.
defaults:
  - bmw
  - override /consensus: arc
task:
  stages: [proxies, train_mcn, distill, train_stereo, evaluate]
  supervision: consensus
