# Proxies of the proxy source (default: matcher + filter) over data.split.
name: proxies     # registered task
overwrite: false  # recompute frames whose proxy file exists (false: resume)
right: false      # also write right-view proxies (proxies_right/), for flip-and-swap training
device: auto      # auto (CUDA when available), cpu, cuda, cuda:1, ...
num_workers: 0    # loader processes reading the frames
protocol: proxy   # scored on the pixels with a proxy, beside the density (Table 1); network: every ground-truth pixel counts
save_viz: false   # also write a sheet per frame (image, ground truth, proxies, their error where there is ground truth, colour bar; grey: no proxy) to output_dir/viz/<id>.png
