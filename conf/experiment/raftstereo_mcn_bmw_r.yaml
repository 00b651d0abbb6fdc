# @package _global_
# Table 3, RAFT-Stereo trained on MCN-BM/W-R proxies, with its official training (a row beyond the paper).
defaults:
  - /base/experiment
  - /recipe/mcn_bmw_r
  - /base/raftstereo
experiment_name: raftstereo_mcn_bmw_r
