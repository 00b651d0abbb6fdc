# Check a dataset folder (data=..., data.root=..., data.split=...) and report its problems.
name: check_data  # registered task
