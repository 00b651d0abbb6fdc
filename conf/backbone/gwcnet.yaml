# GwcNet-gc (Guo et al., CVPR 2019): 40-group correlation + concatenation; H, W multiples of 16.
name: gwcnet         # registered backbone (revlight)
max_disp: ${oc.select:data.max_disp,192}  # soft-argmin over 0..max_disp-1, a multiple of 16 (the dataset's; 192 on KITTI)
num_outputs: 3       # training maps: 3 as in the authors' version; 4 adds GwcNet's classif0 map
loss_weights: [0.5, 0.7, 1.0]  # per output, coarse to fine: GwcNet's 0.5, 0.5, 0.7, 1 less classif0
