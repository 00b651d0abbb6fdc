# @package _global_
# Table 3, RAFT-Stereo trained on MCN-SGM/L-R proxies, with its official training (a row beyond the paper).
defaults:
  - /base/experiment
  - /recipe/mcn_sgml_r
  - /base/raftstereo
experiment_name: raftstereo_mcn_sgml_r
