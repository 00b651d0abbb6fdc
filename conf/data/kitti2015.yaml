# KITTI stereo 2015 (training/ and testing/ with image_2, image_3, disp_occ_0, disp_noc_0, obj_map).
name: kitti2015  # registered dataset
root: ${oc.env:REVLIGHT_DATA,data}/kitti2015  # dataset folder (REVLIGHT_DATA sets the parent)
split: training  # the split a task reads
val_split: null  # split validated on while training (null: none)
limit: null  # read only the first N frames (null: all)
max_disp: 192  # largest disparity of the dataset (matchers and networks default to it)
loader:
  batch_size: 2      # training batch
  num_workers: 2     # loader processes
  crop: [256, 512]   # random training crop [height, width]
  flip_p: 0.5        # probability of the flip rule of the model trained on it
  colour_p: 0.5      # probability of colour augmentation
