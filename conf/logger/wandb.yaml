# Weights & Biases (pip install 'revlight[wandb]').
type: wandb        # lightning WandbLogger; files under output_dir/wandb
project: revlight  # W&B project
name: null         # run name (null: W&B's)
offline: false     # true: keep the run on disk (wandb sync uploads it later)
