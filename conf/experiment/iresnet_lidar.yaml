# @package _global_
# Table 3, iResNet trained on projected LiDAR points.
defaults:
  - override /task: pipeline
  - override /backbone: iresnet
experiment_name: iresnet_lidar
task:
  stages: [train_stereo, evaluate]
  supervision: lidar
hydra:
  run:
    dir: outputs/experiments/${experiment_name}  # fixed: a rerun reuses the finished stages
