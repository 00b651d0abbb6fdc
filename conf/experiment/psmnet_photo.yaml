# @package _global_
# Table 3, PSMNet trained on PHOTO: self-supervised by image reconstruction.
defaults:
  - /base/experiment
  - /recipe/photo
  - override /backbone: psmnet
experiment_name: psmnet_photo
