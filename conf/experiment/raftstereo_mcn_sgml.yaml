# @package _global_
# Table 3, RAFT-Stereo trained on MCN-SGM/L-ARC proxies, with its official training (a row beyond the paper).
defaults:
  - /base/experiment
  - /recipe/mcn_sgml
  - /base/raftstereo
experiment_name: raftstereo_mcn_sgml
