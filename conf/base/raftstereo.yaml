# @package _global_
# RAFT-Stereo trained as the official train_stereo.py trains it, for the raftstereo_* experiments: the sequence loss, AdamW at 2e-4, the one-cycle schedule, gradients clipped at 1.
defaults:
  - override /backbone: raftstereo
  - override /loss: sequence          # the PHOTO row's supervision replaces it with photo
  - override /optimizer: raftstereo
  - override /scheduler: raftstereo
task:
  settings:
    train_stereo:
      task:
        lr: 2.0e-4  # the official rate
      trainer:
        gradient_clip_val: 1.0  # the official clip_grad_norm_
