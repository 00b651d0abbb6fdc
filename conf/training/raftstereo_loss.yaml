# RAFT-Stereo's own loss, the default with backbone=raftstereo (loss=default): the official sequence loss.
defaults:
  - /loss/sequence@_here_
