# @package _global_
# Table 1, MCN-SGM/L-AC: augmentation and consensus over all of D' (AC).
defaults:
  - /base/experiment
  - /recipe/mcn_sgml
  - override /consensus: ac
experiment_name: mcn_sgml_ac
task:
  stages: [proxies, train_mcn, test_proxies, test_distill]  # the MCN trained on data, run on the test data
