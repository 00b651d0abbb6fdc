# @package _global_
# Table 3, Stereodepth trained on projected LiDAR points.
defaults:
  - /base/experiment
  - /recipe/lidar
  - override /backbone: stereodepth
experiment_name: stereodepth_lidar
