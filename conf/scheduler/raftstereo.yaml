# RAFT-Stereo's official schedule (train_stereo.py): one cycle over the run's steps + 100, 1% warm-up, linear annealing, no momentum cycle.
name: onecycle          # torch.optim.lr_scheduler.OneCycleLR, stepped every step
pct_start: 0.01         # the official warm-up share
div_factor: 25.0        # the first rate is task.lr / 25 (OneCycleLR's default, the official)
final_div_factor: 1.0e4 # the last rate is the first / 1e4 (the official)
anneal_strategy: linear # the official
cycle_momentum: false   # the official
extra_steps: 100        # the cycle spans the run's steps + 100 (the official num_steps + 100)
