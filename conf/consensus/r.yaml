# MCN-*-R (Table 1): one inference from a random subset of the proxies.
defaults:
  - arc
  - _self_

n: 1            # one inference
gamma: null     # no C: keep the mean (the one inference) everywhere
augment: false  # no A
