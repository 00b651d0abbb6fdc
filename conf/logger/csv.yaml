# Metrics to output_dir/logs/ as CSV (no extra dependency).
name: csv  # lightning CSVLogger
