# @package _global_
# Table 3, PSMNet trained on projected LiDAR points. Paper (KITTI 2015): D1-all 4.07%.
defaults:
  - /base/experiment
  - override /backbone: psmnet
experiment_name: psmnet_lidar
task:
  stages: [train_stereo, evaluate]
  supervision: lidar
