# The embedded synthetic dataset (KITTI 2015 layout), generated on first use.
name: synth  # registered dataset
root: ${oc.env:REVLIGHT_DATA,data}/synth  # dataset folder (REVLIGHT_DATA sets the parent)
split: training  # the split a task reads
val_split: null  # split validated on while training (null: none)
limit: null  # read only the first N frames (null: all)
max_disp: 64  # largest disparity of the dataset (matchers and networks default to it)
n_train: 400  # training frames (the unlabelled set; ground truth only measures proxies)
n_test: 40  # testing frames
seed: 0  # seed of the scenes
height: 128  # frame height
width: 384  # frame width
textures: mixed  # mixed (the dataset); rich: the same scenes, every surface but the sky textured (set root too)
generate: true  # generate under root when missing
loader:
  batch_size: 2      # training batch
  num_workers: 2     # loader processes
  crop: [128, 384]   # random training crop [height, width]
  flip_p: 0.5        # probability of the flip rule of the model trained on it
  colour_p: 0.5      # probability of colour augmentation
scale:               # the method's constants at this resolution (384 px, 0.31 of KITTI's 1242; docs/data.md)
  wild_window: 5     # WILD's DA, DS and MED window side (11 px at KITTI's width)
  apkr_window: 9     # WILD's APKR window side (25 px at KITTI's width)
  gamma: 3.0         # the consensus's variance threshold, px^2: KITTI's, unchanged (measured: 0.93 and 0.29 keep too few pixels)
schedule:            # training lengths of the pipeline's stages, sized for a 2-core CPU
  train_frames: 40   # training-split frames the stages use (the consensus of both views costs ~6 s a frame here)
  mcn_steps: 400     # MCN training steps (0.7-1.5 s each at width 0.25), or
  mcn_epochs: 10     # epochs, whichever ends first: 40 frames, batch 2 -> 10 x 20 = 200 steps
  mcn_width: 0.25    # MCN channel multiplier (2.7 M parameters; 1.0 is the paper's 42.6 M)
  mcn_p: 0.05        # input-point probability while training (the authors' code; the paper: 1/1000)
  mcn_lr: 1.0e-3     # Adam's rate for so short a run (the authors' code: 1e-4)
  stereo_steps: 250  # stereo training steps (PSMNet: 0.8-2.2 s each on 64 x 192 crops)
  stereo_epochs: 11  # or epochs, whichever ends first (11 x 20 = 220 steps: the epochs end it)
  stereo_crop: [64, 192]  # stereo training crop
  stereo_milestones: [1000000]  # no step of the learning rate in so short a run
  test_split: testing  # the split the pipeline evaluates on
