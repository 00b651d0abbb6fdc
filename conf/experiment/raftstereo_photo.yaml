# @package _global_
# Table 3, RAFT-Stereo trained on PHOTO: self-supervised by image reconstruction, with its official training (a row beyond the paper).
defaults:
  - /base/experiment
  - /recipe/photo
  - /base/raftstereo
experiment_name: raftstereo_photo
