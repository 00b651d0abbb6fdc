# Metrics to output_dir/logs/ as CSV (no extra dependency).
type: csv  # lightning CSVLogger
