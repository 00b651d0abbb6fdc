# Any left/right folders with an optional ground-truth folder, pairs matched by file stem.
name: folder  # registered dataset
root: ${oc.env:REVLIGHT_DATA,data}/stereo  # dataset folder (REVLIGHT_DATA sets the parent)
split: ""  # the split a task reads
val_split: null  # split validated on while training (null: none)
limit: null  # read only the first N frames (null: all)
max_disp: 192  # largest disparity of the dataset (matchers and networks default to it)
left: left  # left image subfolder
right: right  # right image subfolder
gt: null  # ground-truth subfolder (16-bit PNG x256 or PFM; null: none)
gt_noc: null  # non-occluded ground-truth subfolder (null: none)
focal: 0.0  # focal length in px, for depth metrics (0: unknown)
baseline: 0.0  # baseline in m, for depth metrics (0: unknown)
loader:
  batch_size: 2      # training batch
  num_workers: 2     # loader processes
  crop: [256, 512]   # random training crop [height, width]
  flip_p: 0.5        # probability of the flip rule of the model trained on it
  colour_p: 0.5      # probability of colour augmentation
