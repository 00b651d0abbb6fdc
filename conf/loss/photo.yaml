# The PHOTO baseline: image reconstruction (SSIM + L1) and edge-aware smoothness, no proxies.
name: photo          # registered loss
alpha: 0.85          # SSIM's share of the reconstruction error
smooth_weight: 0.001  # weight of edge-aware smoothness (monodepth2)
