# OpenCV semi-global block matching (cv2.StereoSGBM) on the colour pair.
name: opencv_sgbm        # registered matcher (revlight-opencv)
max_disp: ${oc.select:data.max_disp,192}  # largest disparity (the dataset's); OpenCV searches ceil((max_disp+1)/16)*16
block_size: 5            # matched block side (odd)
p1: null                 # small-jump penalty; null: 8 * channels * block_size^2
p2: null                 # large-jump penalty; null: 32 * channels * block_size^2
disp12_max_diff: -1      # OpenCV's own left-right check in px (-1: off; revlight filters do it)
pre_filter_cap: 63       # clip of the x-derivative prefilter
uniqueness_ratio: 10     # % margin of the best cost over the second best
speckle_window_size: 100 # largest speckle region removed (0: off)
speckle_range: 2         # disparity variation inside a speckle region
mode: sgbm               # sgbm (5 paths), hh (8 paths), sgbm_3way or hh4
