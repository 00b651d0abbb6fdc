# Lightning Trainer arguments: every keyword of lightning.Trainer is here, so any is set as
# trainer.KEY=VALUE (null: Lightning's own default). revlight sets logger (the logger group),
# default_root_dir (output_dir) and its checkpoint callbacks (the callbacks group) itself.
accelerator: auto       # cpu, gpu, ... or auto
devices: 1              # devices per node
precision: 32-true      # 16-mixed / bf16-mixed for mixed precision
max_epochs: 10          # epochs, unless max_steps stops earlier
max_steps: -1           # -1: no step limit
log_every_n_steps: 10   # logging interval
val_check_interval: null  # validate every N steps (int) or share of an epoch (float); null: each epoch
gradient_clip_val: null # clip gradients at this norm (null: off)
deterministic: false    # deterministic kernels (slower)
# The rest: Lightning's defaults unless set.
strategy: null          # auto; ddp, fsdp, ... (trainer=ddp sets it)
num_nodes: null         # 1
callbacks: null         # extra callbacks, [{_target_: ...}] (or +callbacks.extra.NAME={_target_: ...})
fast_dev_run: null      # false; true or N: run N batches of each loop, no checkpoints or logs
min_epochs: null
min_steps: null
max_time: null          # e.g. "00:12:00:00" (DD:HH:MM:SS)
limit_train_batches: null  # 1.0; a share (float) or a count (int) of the batches of each epoch
limit_val_batches: null
limit_test_batches: null
limit_predict_batches: null
overfit_batches: null   # 0.0
check_val_every_n_epoch: null  # 1
num_sanity_val_steps: null     # 2; 0 skips the check before training
enable_checkpointing: null     # revlight: on for the trainings, off elsewhere
enable_progress_bar: null      # true
enable_model_summary: null     # revlight: off
accumulate_grad_batches: null  # 1
gradient_clip_algorithm: null  # norm
benchmark: null         # cudnn.benchmark
inference_mode: null    # true
use_distributed_sampler: null  # true
profiler: null          # simple, advanced, pytorch
detect_anomaly: null    # false
barebones: null         # false
plugins: null           # extra plugins (revlight adds its checkpoint IO)
sync_batchnorm: null    # false
reload_dataloaders_every_n_epochs: null  # 0
enable_autolog_hparams: null  # true
model_registry: null
