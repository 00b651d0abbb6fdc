# Weights & Biases (pip install 'revlight[wandb]').
wandb:
  name: wandb        # lightning WandbLogger; files under output_dir/wandb
  project: revlight  # W&B project
  run_name: null     # run name (null: W&B's)
  offline: false     # true: keep the run on disk (wandb sync uploads it later): logger.wandb.offline=true
