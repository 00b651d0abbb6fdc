# @package _global_
# Table 3, GWCNet trained on projected LiDAR points.
defaults:
  - /base/experiment
  - /recipe/lidar
  - override /backbone: gwcnet
experiment_name: gwcnet_lidar
