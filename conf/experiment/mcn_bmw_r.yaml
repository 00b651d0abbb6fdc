# @package _global_
# Table 1, MCN-BM/W-R: one inference from a random subset (R).
defaults:
  - /base/experiment
  - /recipe/mcn_bmw
  - override /consensus: r
experiment_name: mcn_bmw_r
task:
  stages: [proxies, train_mcn, test_proxies, test_distill]  # the MCN trained on data, run on the test data
