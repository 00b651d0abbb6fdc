# @package _global_
# Table 3, GWCNet trained on projected LiDAR points.
defaults:
  - override /task: pipeline
  - override /backbone: gwcnet
experiment_name: gwcnet_lidar
task:
  stages: [train_stereo, evaluate]
  supervision: lidar
hydra:
  run:
    dir: outputs/experiments/${experiment_name}  # fixed: a rerun reuses the finished stages
