# MCN-*-RC (Table 1): random sampling and consensus, no augmentation.
defaults:
  - arc
  - _self_

augment: false  # no A
