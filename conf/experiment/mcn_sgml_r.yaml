# @package _global_
# Table 1, MCN-SGM/L-R: one inference from a random subset (R).
defaults:
  - /base/experiment
  - /recipe/mcn_sgml
  - override /consensus: r
experiment_name: mcn_sgml_r
task:
  stages: [proxies, train_mcn, test_proxies, test_distill]  # the MCN trained on data, run on the test data
