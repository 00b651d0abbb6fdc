# @package _global_
# LiDAR (Table 3): the stereo network trained on the projected LiDAR points.
task:
  stages: [train_stereo, evaluate]
  supervision: lidar
