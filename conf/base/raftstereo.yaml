# @package _global_
# RAFT-Stereo trained as the official train_stereo.py trains it, for the raftstereo_* experiments: its own sequence loss, AdamW and one-cycle schedule (backbone=raftstereo's defaults, conf/training/), at the official 2e-4 with gradients clipped at 1.
defaults:
  - override /backbone: raftstereo
task:
  settings:
    train_stereo:
      task:
        lr: 2.0e-4  # the official rate
      trainer:
        gradient_clip_val: 1.0  # the official clip_grad_norm_
