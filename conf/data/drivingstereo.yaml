# DrivingStereo (<split>-left-image/, <split>-right-image/, <split>-disparity-map/).
defaults:
  - /base/data@_here_  # val_split, limit, max_disp, the loader: the keys every dataset has
  - _self_
name: drivingstereo  # registered dataset
root: ${oc.env:REVLIGHT_DATA,data}/drivingstereo  # dataset folder (REVLIGHT_DATA sets the parent)
split: test  # the split a task reads
