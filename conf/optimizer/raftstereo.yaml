# RAFT-Stereo's official optimiser (train_stereo.py): AdamW, its rate task.lr (the official 2e-4).
name: adamw           # torch.optim.AdamW
betas: [0.9, 0.999]   # the official (AdamW's defaults)
weight_decay: 1.0e-5  # the official wdecay
eps: 1.0e-8           # the official
