# @package _global_
# Table 1, BM/W proxies. Paper (KITTI 2015): Noc density 12.3%, D1 1.33%.
defaults:
  - /base/experiment
  - /recipe/bmw
experiment_name: bmw
task:
  stages: [test_proxies]  # the proxies of the test data
