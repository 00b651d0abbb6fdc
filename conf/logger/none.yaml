# No training logger.
none:
  name: none  # nothing is logged
