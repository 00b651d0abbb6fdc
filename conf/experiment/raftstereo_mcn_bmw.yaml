# @package _global_
# Table 3, RAFT-Stereo trained on MCN-BM/W-ARC proxies (the paper's method), with its official training (a row beyond the paper).
defaults:
  - /base/experiment
  - /recipe/mcn_bmw
  - /base/raftstereo
experiment_name: raftstereo_mcn_bmw
