# Distributed data parallel: one process per device, launched by Lightning (rank 0 is the
# command itself). Gloo on CPUs, NCCL on GPUs. Training splits each epoch's frames between the
# processes; task=distill splits the frames (each written once, by the process that owns it).
defaults:
  - default
strategy: ddp           # Lightning's DDP (subprocess launcher: works from the command line)
devices: auto           # every visible GPU; on a CPU machine trainer.devices=2 runs two processes
num_nodes: 1            # machines (SLURM or torchrun set the ranks)
sync_batchnorm: false   # batch statistics over all processes (slower, for tiny per-GPU batches)
