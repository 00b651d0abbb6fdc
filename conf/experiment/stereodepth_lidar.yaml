# @package _global_
# Table 3, Stereodepth trained on projected LiDAR points.
defaults:
  - override /task: pipeline
  - override /backbone: stereodepth
experiment_name: stereodepth_lidar
task:
  stages: [train_stereo, evaluate]
  supervision: lidar
hydra:
  run:
    dir: outputs/experiments/${experiment_name}  # fixed: a rerun reuses the finished stages
