# Train on one GPU, mixed precision.
defaults:
  - default
accelerator: gpu       # CUDA
precision: 16-mixed    # mixed precision
