# Any left/right folders with an optional ground-truth folder, pairs matched by file stem.
defaults:
  - /base/data@_here_  # val_split, limit, max_disp, the loader: the keys every dataset has
  - _self_
name: folder  # registered dataset
root: ${oc.env:REVLIGHT_DATA,data}/stereo  # dataset folder (REVLIGHT_DATA sets the parent)
split: ""  # the split a task reads
left: left  # left image subfolder
right: right  # right image subfolder
gt: null  # ground-truth subfolder (16-bit PNG x256 or PFM; null: none)
gt_noc: null  # non-occluded ground-truth subfolder (null: none)
focal: 0.0  # focal length in px, for depth metrics (0: unknown)
baseline: 0.0  # baseline in m, for depth metrics (0: unknown)
