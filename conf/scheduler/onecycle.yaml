# One cycle: warm up to task.lr, then anneal, over the run's steps (needs a step or epoch limit).
name: onecycle          # torch.optim.lr_scheduler.OneCycleLR, stepped every step
pct_start: 0.3          # share of the run spent warming up
div_factor: 25.0        # the first rate is task.lr / div_factor
final_div_factor: 1.0e4 # the last rate is the first / final_div_factor
anneal_strategy: cos    # cos (OneCycleLR's default) or linear
cycle_momentum: true    # cycle the momentum (Adam's beta1) against the rate, where the optimiser has one
extra_steps: 0          # the cycle spans the run's steps + these (RAFT-Stereo's: 100)
