# No training logger.
name: none  # nothing is logged
