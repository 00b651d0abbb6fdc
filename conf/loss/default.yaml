# The network's own proxy loss where it has one (conf/training/<backbone>_loss.yaml: RAFT-Stereo's sequence loss), else the authors' smooth L1.
defaults:
  - proxy
  - optional /training@_here_: ${backbone}_loss
