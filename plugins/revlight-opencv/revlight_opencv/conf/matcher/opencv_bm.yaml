# OpenCV block matching (cv2.StereoBM) on grey images.
name: opencv_bm          # registered matcher (revlight-opencv)
max_disp: ${oc.select:data.max_disp,192}  # largest disparity (the dataset's); OpenCV searches ceil((max_disp+1)/16)*16
block_size: 15           # matched block side (odd, 5..255)
pre_filter_cap: 31       # clip of the prefiltered image
texture_threshold: 10    # minimum texture for a valid match
uniqueness_ratio: 15     # % margin of the best cost over the second best
speckle_window_size: 100 # largest speckle region removed (0: off)
speckle_range: 32        # disparity variation inside a speckle region
