# @package _global_
# Table 4, PSMNet trained on MCN-BM/W-ARC proxies, tested on DrivingStereo (K -> DS with `data=kitti_raw`).
defaults:
  - psmnet_mcn_bmw
experiment_name: psmnet_mcn_bmw_drivingstereo
test_data: drivingstereo  # evaluate on this dataset config instead of data's testing split
