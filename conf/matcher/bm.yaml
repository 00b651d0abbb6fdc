# Census block matching: 5 x 5 census Hamming costs summed over a box, winner-take-all.
name: bm             # registered matcher (revlight)
max_disp: 192        # largest candidate disparity (the authors' 192 at KITTI resolution)
census_window: 5     # census window side, 3 or 5 (5 x 5: 24-bit codes)
block: 5             # side of the box the per-pixel Hamming costs are summed over (odd)
