# monoResMatch (Tosi et al., CVPR 2019) with a sparse-disparity input: the paper's MCN.
name: monoresmatch   # registered completion network (revlight)
in_channels: 4       # 4 = RGB + sparse disparities (the MCN); 5 = + their validity mask; 3 = the original monocular network
initial_scales: 4    # initial-estimation scales returned (1..7, the finest ones); authors' loss: 4
max_displacement: 20  # largest |shift| of the refinement's correlation, px at half resolution
width: 1.0           # channel multiplier: 1.0 = the original network (42.6 M parameters)
native: auto         # the correlation in revlight.native's C kernels on the CPU (auto: where they compile; false: the torch code)
