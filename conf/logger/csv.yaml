# Metrics to output_dir/logs/ as CSV (no extra dependency). Several loggers at once:
# logger=[tensorboard,csv]; each option's settings sit under its name (logger.csv.KEY=...).
csv:
  name: csv  # lightning CSVLogger
