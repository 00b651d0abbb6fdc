# @package _global_
# BM/W proxies (Table 1): census block matching filtered by WILD, the proxies train the stereo network.
defaults:
  - override /matcher: bm
  - override /filter: wild
task:
  stages: [proxies, train_stereo, evaluate]
  supervision: proxies
