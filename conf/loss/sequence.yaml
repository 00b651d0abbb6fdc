# RAFT-Stereo's sequence loss (the official train_stereo.py): L1 of every update on valid proxy pixels, weighted gamma 0.9 towards the last.
name: sequence        # registered loss
weights: null         # per update, first to last (null: the backbone's loss_weights, RAFT-Stereo's gamma 0.9 sequence)
max_value: 700.0      # proxies at or above it are left out (the official max_flow)
max_disp_mask: false  # also ignore proxies at or beyond the network's max_disp (false: the official loss counts them)
beta: 0.0             # smooth L1's transition point (0: the L1, the official)
