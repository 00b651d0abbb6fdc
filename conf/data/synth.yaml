# The embedded synthetic dataset (KITTI 2015 layout), generated on first use.
defaults:
  - /base/data@_here_  # val_split, limit, max_disp, the loader: the keys every dataset has
  - override /schedule@_global_.schedule: synth  # the pipeline's training lengths for it (conf/schedule/synth.yaml)
  - _self_
name: synth  # registered dataset
root: ${oc.env:REVLIGHT_DATA,data}/synth  # dataset folder (REVLIGHT_DATA sets the parent)
split: training  # the split a task reads
max_disp: 64  # largest disparity of the dataset (matchers and networks default to it)
n_train: 400  # training frames (the unlabelled set; ground truth only measures proxies)
n_test: 40  # testing frames
seed: 0  # seed of the scenes
height: 128  # frame height
width: 384  # frame width
textures: mixed  # mixed (the dataset); rich: the same scenes, every surface but the sky textured (set root too)
generate: true  # generate under root when missing
loader:
  crop: [128, 384]   # random training crop [height, width]: whole frames
scale:               # the method's constants at this resolution (384 px, 0.31 of KITTI's 1242; docs/data.md)
  wild_window: 5     # WILD's DA, DS and MED window side (11 px at KITTI's width)
  apkr_window: 9     # WILD's APKR window side (25 px at KITTI's width)
  gamma: 3.0         # the consensus's variance threshold, px^2: KITTI's, unchanged (measured: 0.93 and 0.29 keep too few pixels)
