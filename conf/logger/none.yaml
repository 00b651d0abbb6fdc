# No training logger.
type: none  # nothing is logged
