# Score predictions=DIR (one <id>.png per frame), or ckpt=PATH run first, against data's ground truth.
name: evaluate    # registered task
save_viz: false   # also write a sheet per frame (image, ground truth, prediction, error, colour bar) to output_dir/viz/<id>.png
per_image: true   # average metrics per image (false: pool all pixels)
protocol: network # network: every pixel with ground truth counts, a missing prediction with its full error (the authors' test/kitti.py); proxy: only the pixels with a value, beside the density (Table 1)
max_depth: 80.0   # depth cap of the depth metrics, metres
baseline: ${oc.select:data.depth_baseline,null}  # m: the depth metrics' stereo baseline (the dataset's data.depth_baseline: KITTI's 0.54 of the authors' code); null: the calibration's
overwrite: false  # with ckpt=PATH: recompute predictions that exist (false: resume)
device: auto      # where ckpt=PATH runs: auto (CUDA when available), cpu, cuda, ...
