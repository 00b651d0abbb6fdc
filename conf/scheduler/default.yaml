# The network's own schedule where it has one (conf/training/<backbone>_scheduler.yaml: RAFT-Stereo's one cycle), else the authors' steps.
defaults:
  - multistep
  - optional /training@_here_: ${backbone}_scheduler
