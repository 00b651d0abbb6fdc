# Callbacks of every training, besides checkpoints/last.ckpt (always kept, for resuming).
best: true          # keep checkpoints/best.ckpt by `monitor` where the training validates
monitor: null       # validation metric to follow (null: val/all_d1, logged by every training)
mode: min           # lower is better
lr_monitor: true    # log the learning rate every step (with a logger)
progress_bar: true  # Lightning's progress bar (rate, ETA) on stderr
early_stopping: null  # {patience: N, min_delta: D}: stop when `monitor` stops improving
extra: {}           # more callbacks: NAME: {_target_: a.Callback, ...arguments}
