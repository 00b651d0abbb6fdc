# Middlebury v3 (MiddEval3/trainingQ/<Scene>/im0.png, im1.png, disp0GT.pfm, mask0nocc.png).
name: middlebury  # registered dataset
root: ${oc.env:REVLIGHT_DATA,data}/MiddEval3  # dataset folder (REVLIGHT_DATA sets the parent)
split: trainingQ  # the split a task reads
val_split: null  # split validated on while training (null: none)
limit: null  # read only the first N frames (null: all)
max_disp: 192  # largest disparity of the dataset (matchers and networks default to it)
loader:
  batch_size: 2      # training batch
  num_workers: 2     # loader processes
  crop: [256, 512]   # random training crop [height, width]
  flip_p: 0.5        # probability of the flip rule of the model trained on it
  colour_p: 0.5      # probability of colour augmentation
