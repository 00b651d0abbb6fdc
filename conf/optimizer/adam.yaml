# Adam, the authors' optimiser of the MCN and the stereo networks (its rate: task.lr).
name: adam            # torch.optim.Adam
betas: [0.9, 0.999]   # the authors'
weight_decay: 0.0     # L2 penalty (none in the authors' code)
