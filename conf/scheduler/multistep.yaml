# The authors' step schedule: the rate times task.lr_factor at each milestone: after each of
# task.lr_milestones (epochs) for the stereo networks, at each of task.lr_shares (shares of the
# run's steps) for the MCN.
name: multistep  # torch.optim.lr_scheduler.MultiStepLR
