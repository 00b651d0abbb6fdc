# KITTI raw (<date>/<date>_drive_<n>_sync/image_02/data, image_03, velodyne_points; calib per date).
name: kitti_raw  # registered dataset
root: ${oc.env:REVLIGHT_DATA,data}/kitti_raw  # dataset folder (REVLIGHT_DATA sets the parent)
split: kitti_raw_train  # the paper's training split (all: every drive found, or a file list)
val_split: null  # split validated on while training (null: none)
limit: null  # read only the first N frames (null: all)
max_disp: 192  # largest disparity of the dataset (matchers and networks default to it)
skip_missing: false  # leave out listed frames missing under root (false: fail)
loader:
  batch_size: 2      # training batch
  num_workers: 2     # loader processes
  crop: [256, 512]   # random training crop [height, width]
  flip_p: 0.5        # probability of the flip rule of the model trained on it
  colour_p: 0.5      # probability of colour augmentation
schedule:            # the pipeline's training lengths: the authors' protocol where known
  mcn_epochs: 10     # MCN epochs (revlight's choice: the authors' MCN schedule is unpublished)
  mcn_width: 1.0     # the paper's monoResMatch
  stereo_epochs: 11  # stereo epochs (the authors' PSMNet code)
  stereo_milestones: [8]  # the rate halves after epoch 8
  stereo_crop: [192, 640]  # stereo training crop (the authors' code)
