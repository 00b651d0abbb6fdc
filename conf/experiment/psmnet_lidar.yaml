# @package _global_
# Table 3, PSMNet trained on projected LiDAR points. Paper (KITTI 2015): D1-all 4.07%.
defaults:
  - override /task: pipeline
  - override /backbone: psmnet
experiment_name: psmnet_lidar
task:
  stages: [train_stereo, evaluate]
  supervision: lidar
hydra:
  run:
    dir: outputs/experiments/${experiment_name}  # fixed: a rerun reuses the finished stages
