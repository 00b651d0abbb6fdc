# @package _global_
# Table 3, GWCNet trained on PHOTO: self-supervised by image reconstruction.
defaults:
  - /base/experiment
  - override /backbone: gwcnet
experiment_name: gwcnet_photo
task:
  stages: [train_stereo, evaluate]
  supervision: photo
