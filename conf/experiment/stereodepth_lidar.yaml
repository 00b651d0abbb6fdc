# @package _global_
# Table 3, Stereodepth trained on projected LiDAR points.
defaults:
  - /base/experiment
  - override /backbone: stereodepth
experiment_name: stereodepth_lidar
task:
  stages: [train_stereo, evaluate]
  supervision: lidar
