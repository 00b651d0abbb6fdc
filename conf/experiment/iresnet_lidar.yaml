# @package _global_
# Table 3, iResNet trained on projected LiDAR points.
defaults:
  - /base/experiment
  - /recipe/lidar
  - override /backbone: iresnet
experiment_name: iresnet_lidar
