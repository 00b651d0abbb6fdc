# @package hydra.launcher
# Multirun jobs as SLURM jobs through submitit (pip install -e ".[slurm]"):
#   python -m revlight -m hydra/launcher=slurm hydra.launcher.partition=gpu \
#       +experiment=psmnet_mcn_bmw,gwcnet_mcn_bmw data=kitti_raw data.root=... trainer=gpu
# Each job is one SLURM job; with trainer=ddp set tasks_per_node and gpus_per_node to
# trainer.devices (Lightning reads the ranks from SLURM). Any key of the submitit_slurm
# launcher can be overridden: hydra.launcher.account=..., hydra.launcher.qos=...
defaults:
  - submitit_slurm
submitit_folder: ${hydra.sweep.dir}/.submitit/%j  # submitit's job files and logs
timeout_min: 1440      # a day: the paper's PSMNet schedule on one GPU fits
nodes: 1               # machines per job
tasks_per_node: 1      # processes per machine (= trainer.devices under trainer=ddp)
gpus_per_node: 1       # GPUs per machine
cpus_per_task: 8       # loader workers + the main process
mem_gb: 64             # host memory per machine
partition: null        # the cluster's partition (required by most clusters)
max_num_timeout: 3     # requeue a job that hits the time limit or is preempted, up to 3 times
