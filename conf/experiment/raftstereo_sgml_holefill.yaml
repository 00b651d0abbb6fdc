# @package _global_
# Table 3, RAFT-Stereo trained on SGM/L proxies with hole filling, with its official training (a row beyond the paper).
defaults:
  - /base/experiment
  - /recipe/sgml_holefill
  - /base/raftstereo
experiment_name: raftstereo_sgml_holefill
