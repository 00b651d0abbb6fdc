# AdamW: Adam with decoupled weight decay (its rate: task.lr).
name: adamw           # torch.optim.AdamW
betas: [0.9, 0.999]   # as Adam's
weight_decay: 0.01    # decoupled weight decay (torch's default)
