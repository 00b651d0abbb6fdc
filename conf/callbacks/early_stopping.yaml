# The default callbacks plus early stopping on the validation metric (where the training validates).
defaults:
  - default
  - _self_

early_stopping:
  patience: 3       # validations without improvement before stopping
  min_delta: 0.0    # smallest change that counts as an improvement
