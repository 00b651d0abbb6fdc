# The paper's protocol on KITTI raw (data=kitti_raw picks it): the authors' stereo crop.
defaults:
  - paper
  - _self_

stereo_crop: [192, 640]  # stereo training crop (the authors' code)
