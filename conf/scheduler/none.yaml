# A constant rate: task.lr throughout.
name: none  # no scheduler
