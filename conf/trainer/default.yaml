# Lightning Trainer arguments (any Trainer keyword is accepted: trainer.max_steps=100).
accelerator: auto       # cpu, gpu, ... or auto
devices: 1              # devices per node
precision: 32-true      # 16-mixed / bf16-mixed for mixed precision
max_epochs: 10          # epochs, unless max_steps stops earlier
max_steps: -1           # -1: no step limit
log_every_n_steps: 10   # logging interval
val_check_interval: null  # validate every N steps (int) or share of an epoch (float); null: each epoch
gradient_clip_val: null # clip gradients at this norm (null: off)
deterministic: false    # deterministic kernels (slower)
