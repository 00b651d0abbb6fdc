# Census block matching: 5 x 5 census Hamming costs summed over a box, winner-take-all.
# The defaults are the BMVC 2017 program's (Tosi et al.) that made the paper's BM/W proxies.
name: bm             # registered matcher (revlight)
max_disp: ${oc.select:data.max_disp,192}  # largest candidate disparity: the dataset's (192 on KITTI)
census_window: 5     # census window side, 3 or 5 (5 x 5: 24-bit codes)
block: 5             # side of the box the per-pixel Hamming costs are summed over (odd)
edges: authors       # authors: the program's: census 0 within 2 px of the border, x - d < 0 matched against column 0, border boxes summed over their in-image cells; valid: x - d < 0 impossible (+inf) and boxes rescaled from their valid cells (no border bias)
grey: opencv         # opencv: census on OpenCV's 8-bit grey (cvtColor BGR2GRAY), as the program; luma: on the float ITU-R 601 luma
native: auto         # C kernels (revlight.native) for the authors volume, self-matching and winner-take-all of CPU tensors: auto (where a C compiler builds them), true, false (the torch code); the same numbers
