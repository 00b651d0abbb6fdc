# @package _global_
# PHOTO (Table 3): the stereo network trained on image reconstruction alone, no proxies.
task:
  stages: [train_stereo, evaluate]
  supervision: photo
