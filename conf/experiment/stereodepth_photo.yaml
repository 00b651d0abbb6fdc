# @package _global_
# Table 3, Stereodepth trained on PHOTO: self-supervised by image reconstruction. Paper (KITTI 2015): D1-all 7.12%.
defaults:
  - /base/experiment
  - /recipe/photo
  - override /backbone: stereodepth
experiment_name: stereodepth_photo
