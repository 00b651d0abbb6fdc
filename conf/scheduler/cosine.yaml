# Cosine decay from task.lr to min_lr over the run's steps.
name: cosine  # torch.optim.lr_scheduler.CosineAnnealingLR, stepped every step
min_lr: 0.0   # the rate at the last step
