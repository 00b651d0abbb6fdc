# @package _global_
# Table 3, GWCNet trained on projected LiDAR points.
defaults:
  - /base/experiment
  - override /backbone: gwcnet
experiment_name: gwcnet_lidar
task:
  stages: [train_stereo, evaluate]
  supervision: lidar
