# The network's own optimiser where it has one (conf/training/<backbone>_optimizer.yaml: RAFT-Stereo's AdamW), else Adam, the authors'.
defaults:
  - adam
  - optional /training@_here_: ${backbone}_optimizer
