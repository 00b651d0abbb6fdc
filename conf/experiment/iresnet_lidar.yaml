# @package _global_
# Table 3, iResNet trained on projected LiDAR points.
defaults:
  - /base/experiment
  - override /backbone: iresnet
experiment_name: iresnet_lidar
task:
  stages: [train_stereo, evaluate]
  supervision: lidar
