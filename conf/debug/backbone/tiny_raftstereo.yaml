# debug=tiny with RAFT-Stereo: few updates (its official 32 in eval and 22 in training cost a tiny run most of its time).
iters: 4        # updates in eval mode
train_iters: 3  # updates in training mode (its sequence loss weighs these three)
