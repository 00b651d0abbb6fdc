# Training lengths sized for a 2-core CPU on the embedded synthetic data (data=synth picks it).
defaults:
  - paper
  - _self_

train_frames: 40   # training-split frames the stages use (the consensus of both views costs ~6 s a frame here)
mcn_steps: 2000    # MCN steps (about 0.3 s each at width 0.25 on 128 x 192 crops, 2 cores): 100 epochs of 40 frames, batch 2
mcn_epochs: -1     # no epoch limit: the steps end it
mcn_crop: [128, 192]  # MCN training crop: the full height and half the width (the authors' 256 x 512 of 384 x 1280 keep 2/3 x 0.4; 64-row crops leave the 1/64 scale one row, and the MCN 69.9% dense at D1 15.6%, docs/benchmarks.md)
mcn_width: 0.25    # MCN channel multiplier (2.7 M parameters; 1.0 is the paper's 42.6 M)
mcn_lr: 1.0e-3     # the MCN's Adam rate for so short a run (the authors' code: 1e-4)
stereo_steps: 800  # stereo steps (PSMNet: about 0.65 s each on 64 x 192 crops, 2 cores): 40 epochs of 40 frames, batch 2 (250 steps left PSMNet at D1 50.6%, 800 at 34.6%: docs/benchmarks.md)
stereo_epochs: 40  # the same length in epochs (paper.yaml's 11 would end it at 220 steps)
stereo_crop: [64, 192]  # stereo training crop
stereo_milestones: [1000000]  # no step of the learning rate in so short a run
