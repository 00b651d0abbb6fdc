# MCN-*-AC (Table 1): augmentation and consensus over all the proxies as input (no random sampling).
defaults:
  - arc
  - _self_

random_sampling: false  # no R: every inference reads all the proxies
