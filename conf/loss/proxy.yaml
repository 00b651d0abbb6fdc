# Supervision by proxies: weighted multi-scale smooth L1 on valid proxy pixels.
name: proxy    # registered loss
weights: null  # per backbone output, coarse to fine (null: the backbone's loss_weights)
beta: 1.0      # smooth L1's transition point
max_disp_mask: false  # also ignore proxies at or beyond the network's max_disp, which it cannot reach (false: the authors' training counts them)
