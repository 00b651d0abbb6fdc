# @package _global_
# Table 3, PSMNet trained on PHOTO: self-supervised by image reconstruction.
defaults:
  - override /task: pipeline
  - override /backbone: psmnet
experiment_name: psmnet_photo
task:
  stages: [train_stereo, evaluate]
  supervision: photo
hydra:
  run:
    dir: outputs/experiments/${experiment_name}  # fixed: a rerun reuses the finished stages
