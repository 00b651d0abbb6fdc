# @package _global_
# MCN-SGM/L-R: one inference of the MCN trained on SGM/L proxies from a random subset of them.
defaults:
  - mcn_sgml
  - override /consensus: r
