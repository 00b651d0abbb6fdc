# TensorBoard event files under output_dir/logs (pip install 'revlight[tensorboard]').
tensorboard:
  name: tensorboard  # lightning TensorBoardLogger; view with: tensorboard --logdir OUTPUT_DIR/logs
  version: null      # run subfolder (null: version_0, version_1, ...)
