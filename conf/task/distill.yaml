# Consensus proxies from ckpt=PATH (a train_mcn checkpoint) and proxies=DIR (its inputs).
# The consensus group sets n, gamma, p, R and A; trainer.* picks devices (several split frames).
name: distill        # registered task
overwrite: false     # recompute frames whose consensus file exists (false: resume)
save_variance: true  # also write the variance of the inferences (variance/<id>.png, px^2 x 256)
num_workers: 0       # loader processes reading the frames
