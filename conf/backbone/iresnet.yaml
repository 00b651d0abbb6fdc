# iResNet (Liang et al., CVPR 2018), the authors' PyTorch version; H and W multiples of 64.
name: iresnet        # registered backbone (revlight)
max_disp: 192        # ignored: the correlation fixes the range (+-40 px at 1/4 resolution)
loss_weights: [1, 1, 1, 1, 1, 1]  # disp2 r_res2 disp1 r_res1 disp0 r_res0: unpublished, equal
