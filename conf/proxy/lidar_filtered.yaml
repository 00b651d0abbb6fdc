# The projected LiDAR points that agree with the matcher group's stereo estimate.
name: lidar          # registered proxy source
matcher: ${matcher}  # stereo estimate to filter against
threshold: 3.0       # largest disagreement kept, px
