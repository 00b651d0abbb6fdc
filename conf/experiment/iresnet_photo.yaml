# @package _global_
# Table 3, iResNet trained on PHOTO: self-supervised by image reconstruction.
defaults:
  - /base/experiment
  - override /backbone: iresnet
experiment_name: iresnet_photo
task:
  stages: [train_stereo, evaluate]
  supervision: photo
