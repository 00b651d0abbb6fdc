# @package _global_
# Table 1, MCN-SGM/L-RC: random sampling and consensus (RC).
defaults:
  - /base/experiment
  - /recipe/mcn_sgml
  - override /consensus: rc
experiment_name: mcn_sgml_rc
task:
  stages: [proxies, train_mcn, test_proxies, test_distill]  # the MCN trained on data, run on the test data
