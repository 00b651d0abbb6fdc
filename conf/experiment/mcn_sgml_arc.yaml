# @package _global_
# Table 1, MCN-SGM/L-ARC: random sampling, augmentation and consensus (ARC, the paper's method). Paper (KITTI 2015): Noc density 92.5%, D1 2.78%.
defaults:
  - /base/experiment
  - /recipe/mcn_sgml
experiment_name: mcn_sgml_arc
task:
  stages: [proxies, train_mcn, test_proxies, test_distill]  # the MCN trained on data, run on the test data
