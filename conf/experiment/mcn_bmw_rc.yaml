# @package _global_
# Table 1, MCN-BM/W-RC: random sampling and consensus (RC).
defaults:
  - /base/experiment
  - /recipe/mcn_bmw
  - override /consensus: rc
experiment_name: mcn_bmw_rc
task:
  stages: [proxies, train_mcn, test_proxies, test_distill]  # the MCN trained on data, run on the test data
