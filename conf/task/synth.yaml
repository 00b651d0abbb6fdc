# Write the embedded synthetic dataset (data=synth) under data.root.
name: synth       # registered task
overwrite: false  # re-render frames that already exist
