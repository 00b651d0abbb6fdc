# ETH3D two-view (two_view_training/<scene>/ and two_view_training_gt/<scene>/).
defaults:
  - /base/data@_here_  # val_split, limit, max_disp, the loader: the keys every dataset has
  - _self_
name: eth3d  # registered dataset
root: ${oc.env:REVLIGHT_DATA,data}/eth3d  # dataset folder (REVLIGHT_DATA sets the parent)
split: two_view_training  # the split a task reads
max_disp: 64  # largest disparity of the dataset (matchers and networks default to it)
