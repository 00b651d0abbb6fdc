# @package _global_
# Table 1, MCN-BM/W-AC: augmentation and consensus over all of D' (AC).
defaults:
  - /base/experiment
  - /recipe/mcn_bmw
  - override /consensus: ac
experiment_name: mcn_bmw_ac
task:
  stages: [proxies, train_mcn, test_proxies, test_distill]  # the MCN trained on data, run on the test data
