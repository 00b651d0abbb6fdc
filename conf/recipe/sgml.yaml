# @package _global_
# SGM/L proxies (Table 1): SGM filtered by the left-right check, the proxies train the stereo network.
defaults:
  - override /matcher: sgm
  - override /filter: lrc
task:
  stages: [proxies, train_stereo, evaluate]
  supervision: proxies
