# @package _global_
# Table 4, PSMNet trained on MCN-BM/W-ARC proxies, tested on eth3d.
defaults:
  - psmnet_mcn_bmw
experiment_name: psmnet_mcn_bmw_eth3d
test_data: eth3d  # evaluate on this dataset config instead of data's testing split
