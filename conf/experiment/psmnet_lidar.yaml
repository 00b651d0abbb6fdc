# @package _global_
# Table 3, PSMNet trained on projected LiDAR points. Paper (KITTI 2015): D1-all 4.07%.
defaults:
  - /base/experiment
  - /recipe/lidar
  - override /backbone: psmnet
experiment_name: psmnet_lidar
