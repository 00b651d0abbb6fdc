# RAFT-Stereo's own optimiser, the default with backbone=raftstereo (optimizer=default): the official AdamW.
defaults:
  - /optimizer/raftstereo@_here_
