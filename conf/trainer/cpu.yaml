# Train on the CPU.
defaults:
  - default
accelerator: cpu  # force the CPU
