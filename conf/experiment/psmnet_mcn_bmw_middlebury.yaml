# @package _global_
# Table 4, PSMNet trained on MCN-BM/W-ARC proxies, tested on middlebury.
defaults:
  - psmnet_mcn_bmw
experiment_name: psmnet_mcn_bmw_middlebury
test_data: middlebury  # evaluate on this dataset config instead of data's testing split
