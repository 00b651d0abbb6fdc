# Disparities of ckpt=PATH for left=FILE right=FILE, or for every frame of data.split.
name: predict     # registered task
device: auto      # auto (CUDA when available), cpu, cuda, ...
save_viz: false   # also write KITTI colour maps to output_dir/viz/
overwrite: false  # recompute frames whose prediction exists (false: resume)
