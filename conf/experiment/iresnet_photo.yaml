# @package _global_
# Table 3, iResNet trained on PHOTO: self-supervised by image reconstruction.
defaults:
  - /base/experiment
  - /recipe/photo
  - override /backbone: iresnet
experiment_name: iresnet_photo
