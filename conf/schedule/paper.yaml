# The pipeline's training lengths on a full-size dataset: the paper's protocol where the
# authors published it (the default: every dataset config without a schedule of its own).
train_frames: null   # training-split frames the stages use (null: all of them, or data.limit)
mcn_steps: -1        # MCN training steps (-1: no limit; its epochs end it)
mcn_epochs: 10       # MCN epochs (revlight's choice: the authors' MCN schedule is unpublished)
mcn_width: 1.0       # MCN channel multiplier (1.0: the paper's monoResMatch, 42.6 M parameters)
mcn_p: 0.001         # input-point probability while training (the paper: 1/1000)
mcn_lr: 1.0e-4       # the MCN's Adam rate (the authors' code)
stereo_steps: -1     # stereo training steps (-1: no limit; its epochs end it)
stereo_epochs: 11    # stereo epochs (the authors' PSMNet code)
stereo_crop: null    # stereo training crop [height, width] (null: data.loader.crop)
stereo_milestones: [8]  # epochs after which the stereo rate halves (task.lr_milestones; the authors': 8 of 11)
test_split: testing  # the split the pipeline evaluates on
