# @package _global_
# Table 1, MCN-BM/W-ARC: random sampling, augmentation and consensus (ARC, the paper's method). Paper (KITTI 2015): Noc density 86.8%, D1 3.16%.
defaults:
  - /base/experiment
  - /recipe/mcn_bmw
experiment_name: mcn_bmw_arc
task:
  stages: [proxies, train_mcn, test_proxies, test_distill]  # the MCN trained on data, run on the test data
