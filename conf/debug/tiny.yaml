# @package _global_
# debug=tiny: any command shrunk to a run of a minute or two on a CPU (frames, steps, crops,
# network width, consensus N). The one place the tiny settings live: the tests, the benchmarks'
# smoke runs and the documented commands' checks use it. What a dataset needs beyond these
# (the synthetic one's frame count and size) is in conf/debug/data/tiny_<dataset>.yaml, what a
# network needs (RAFT-Stereo's updates) in conf/debug/backbone/tiny_<backbone>.yaml.
defaults:
  - override /logger: none  # no log files

debug_mode: tiny  # names this config (the pipeline composes test_data=... with it too)
data:
  limit: 2        # the first 2 frames of every split
  max_disp: 48    # matchers and networks default to it
  loader:
    num_workers: 0      # no loader processes
    crop: [64, 128]     # training crop (multiples of 64, as the MCN needs)
schedule:
  train_frames: 2     # training frames the pipeline's stages use
  mcn_steps: 1        # one MCN step
  mcn_epochs: 1
  mcn_width: 0.25     # MCN channel multiplier
  mcn_crop: null      # data.loader.crop
  stereo_steps: 1     # one stereo step
  stereo_epochs: 1
  stereo_crop: null   # data.loader.crop
trainer:
  max_steps: 1        # a training task run alone: one step (trainer.max_steps=N: N steps)
  max_epochs: -1      # the steps end it, however few the frames
completion:
  width: 0.25         # the MCN's channel multiplier in a task run alone (the pipeline's: schedule.mcn_width)
consensus:
  n: 2                # inferences of the consensus
