# Census block matching: 5 x 5 census Hamming costs summed over a box, winner-take-all.
name: bm             # registered matcher (revlight)
max_disp: ${oc.select:data.max_disp,192}  # largest candidate disparity: the dataset's (192 on KITTI)
census_window: 5     # census window side, 3 or 5 (5 x 5: 24-bit codes)
block: 5             # side of the box the per-pixel Hamming costs are summed over (odd)
