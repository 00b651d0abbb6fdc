# @package _global_
# Table 3, RAFT-Stereo trained on SGM/L proxies, with its official training (a row beyond the paper).
defaults:
  - /base/experiment
  - /recipe/sgml
  - /base/raftstereo
experiment_name: raftstereo_sgml
