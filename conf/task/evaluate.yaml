# Score predictions=DIR (one <id>.png per frame), or ckpt=PATH run first, against data's ground truth.
name: evaluate    # registered task
save_viz: false   # also write a sheet per frame (image, ground truth, prediction, error, colour bar) to output_dir/viz/<id>.png
per_image: true   # average metrics per image (false: pool all pixels)
max_depth: 80.0   # depth cap of the depth metrics, metres
device: auto      # where ckpt=PATH runs: auto (CUDA when available), cpu, cuda, ...
