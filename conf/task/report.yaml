# The summary of a multirun sweep (sweep_dir=DIR): DIR/report.md, report.json, report.png.
name: report     # registered task
metric: noc.d1   # <region>.<metric> of each job's metrics.json, plotted against the swept value
x: null          # the swept key along the plot's x axis (null: the first key that varies)
