# Stereodepth: monodepth2's ResNet-18 (not pretrained) on the stacked pair; H, W multiples of 32.
name: stereodepth    # registered backbone (revlight)
max_disp: ${oc.select:data.max_disp,192}  # disp = sigmoid(.) * max_disp, pixels (the dataset's; 192 on KITTI)
loss_weights: [1, 1, 1]  # per output (1/4, 1/2, full): unpublished; monodepth2 weighs all alike
init_disp: null     # heads' disparity at initialisation, px (null: PyTorch's init, about max_disp / 2, the authors')
