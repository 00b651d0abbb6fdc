# Supervision by proxies: weighted multi-scale smooth L1 on valid proxy pixels.
name: proxy    # registered loss
weights: null  # per backbone output, coarse to fine (null: the backbone's loss_weights)
beta: 1.0      # smooth L1's transition point
