# MCN-* (Table 1): one inference from all the proxies, MCN trained without random sampling.
defaults:
  - arc
  - _self_

n: 1                    # one inference
gamma: null             # no C: keep the mean (the one inference) everywhere
random_sampling: false  # no R: the inference reads all the proxies, and the MCN trains on all of them
augment: false          # no A
