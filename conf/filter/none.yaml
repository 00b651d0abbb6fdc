# Keep every pixel that holds a disparity.
name: none  # registered filter
