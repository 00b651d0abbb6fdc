# @package _global_
# Table 1, MCN-SGM/L: plain MCN: trained and run on all of D', one inference.
defaults:
  - /base/experiment
  - /recipe/mcn_sgml
  - override /consensus: plain
experiment_name: mcn_sgml
task:
  stages: [proxies, train_mcn, test_proxies, test_distill]  # the MCN trained on data, run on the test data
