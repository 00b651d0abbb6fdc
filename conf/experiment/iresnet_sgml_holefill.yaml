# @package _global_
# Table 3, iResNet trained on SGM/L proxies with hole filling.
defaults:
  - override /task: pipeline
  - override /backbone: iresnet
  - override /matcher: sgm
  - override /filter: lrc
experiment_name: iresnet_sgml_holefill
task:
  stages: [proxies, train_stereo, evaluate]
  supervision: proxies
proxy:
  holefill: true  # dense proxies
hydra:
  run:
    dir: outputs/experiments/${experiment_name}  # fixed: a rerun reuses the finished stages
