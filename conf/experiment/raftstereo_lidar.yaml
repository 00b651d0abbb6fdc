# @package _global_
# Table 3, RAFT-Stereo trained on projected LiDAR points, with its official training (a row beyond the paper).
defaults:
  - /base/experiment
  - /recipe/lidar
  - /base/raftstereo
experiment_name: raftstereo_lidar
