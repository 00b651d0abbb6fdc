# The projected LiDAR points, raw.
name: lidar       # registered proxy source
matcher: null     # no stereo filtering
threshold: 3.0    # unused without a matcher
