# @package _global_
# Table 3, RAFT-Stereo trained on BM/W proxies, with its official training (a row beyond the paper).
defaults:
  - /base/experiment
  - /recipe/bmw
  - /base/raftstereo
experiment_name: raftstereo_bmw
