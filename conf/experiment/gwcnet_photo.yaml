# @package _global_
# Table 3, GWCNet trained on PHOTO: self-supervised by image reconstruction.
defaults:
  - /base/experiment
  - /recipe/photo
  - override /backbone: gwcnet
experiment_name: gwcnet_photo
