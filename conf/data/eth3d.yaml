# ETH3D two-view (two_view_training/<scene>/ and two_view_training_gt/<scene>/).
name: eth3d  # registered dataset
root: ${oc.env:REVLIGHT_DATA,data}/eth3d  # dataset folder (REVLIGHT_DATA sets the parent)
split: two_view_training  # the split a task reads
val_split: null  # split validated on while training (null: none)
limit: null  # read only the first N frames (null: all)
max_disp: 64  # largest disparity of the dataset (matchers and networks default to it)
loader:
  batch_size: 2      # training batch
  num_workers: 2     # loader processes
  crop: [256, 512]   # random training crop [height, width]
  flip_p: 0.5        # probability of the flip rule of the model trained on it
  colour_p: 0.5      # probability of colour augmentation
