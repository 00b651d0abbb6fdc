# @package _global_
# Table 1, SGM/L proxies. Paper (KITTI 2015): Noc density 86.5%, D1 3.99%.
defaults:
  - /base/experiment
  - /recipe/sgml
experiment_name: sgml
task:
  stages: [test_proxies]  # the proxies of the test data
