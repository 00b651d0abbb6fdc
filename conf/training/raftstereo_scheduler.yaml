# RAFT-Stereo's own schedule, the default with backbone=raftstereo (scheduler=default): the official one cycle.
defaults:
  - /scheduler/raftstereo@_here_
