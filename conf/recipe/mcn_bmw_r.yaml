# @package _global_
# MCN-BM/W-R: one inference of the MCN trained on BM/W proxies from a random subset of them.
defaults:
  - mcn_bmw
  - override /consensus: r
