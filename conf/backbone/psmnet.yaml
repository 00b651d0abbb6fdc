# PSMNet, stacked hourglass (Chang and Chen, CVPR 2018); H and W multiples of 16.
name: psmnet         # registered backbone (revlight)
max_disp: ${oc.select:data.max_disp,192}  # soft-argmin over 0..max_disp-1, a multiple of 16 (the dataset's; 192 on KITTI)
loss_weights: [0.2, 0.6, 1.0]  # per output, coarse to fine: Reversing's README (PSMNet: .5 .7 1)
