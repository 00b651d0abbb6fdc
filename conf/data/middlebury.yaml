# Middlebury v3 (MiddEval3/trainingQ/<Scene>/im0.png, im1.png, disp0GT.pfm, mask0nocc.png).
defaults:
  - /base/data@_here_  # val_split, limit, max_disp, the loader: the keys every dataset has
  - _self_
name: middlebury  # registered dataset
root: ${oc.env:REVLIGHT_DATA,data}/MiddEval3  # dataset folder (REVLIGHT_DATA sets the parent)
split: trainingQ  # the split a task reads
