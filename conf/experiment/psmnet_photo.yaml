# @package _global_
# Table 3, PSMNet trained on PHOTO: self-supervised by image reconstruction.
defaults:
  - /base/experiment
  - override /backbone: psmnet
experiment_name: psmnet_photo
task:
  stages: [train_stereo, evaluate]
  supervision: photo
