# The summary of a multirun sweep (sweep_dir=DIR): DIR/report.md, report.json, report.png (+ .svg with matplotlib).
name: report     # registered task
metric: [noc.d1, noc.epe, noc.density]  # <region>.<metric>s of each job's metrics.json, one panel each against the swept value
columns: [d1, epe, density]  # the metrics the table shows for each region (noc, all): any key of metrics.json's regions, e.g. [valid, correct, accuracy] or [abs_rel, rmse, a1]
x: null          # the swept key along the plot's x axis (null: the first key that varies)
frame: null      # a frame id: report_<id>.png, that frame's map of every job beside its error (with legends)
