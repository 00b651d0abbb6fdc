# RAFT-Stereo (Lipson, Teed, Deng, 3DV 2021), the official princeton-vl/RAFT-Stereo (6068c1a) with its defaults; H and W multiples of 32.
# Its official training: loss=sequence optimizer=raftstereo scheduler=raftstereo task.lr=2e-4 trainer.gradient_clip_val=1.0 (the raftstereo_* experiments set them).
name: raftstereo     # registered backbone (revlight)
max_disp: ${oc.select:data.max_disp,192}  # not a limit of the output: the loss's max_disp_mask and the pictures' scale
iters: 32            # updates in eval mode (the official evaluation's valid_iters)
train_iters: 22      # updates in training mode (the README's training of the released model)
hidden_dims: [128, 128, 128]  # GRU widths, coarsest first
corr_levels: 4       # levels of the correlation pyramid
corr_radius: 4       # lookup offsets -4..4 at each level
n_downsample: 2      # the finest GRU at 1/4 of the input
context_norm: batch  # the context encoder's norm: batch, instance, group, none
n_gru_layers: 3      # GRU levels
shared_backbone: false  # features from the context encoder's trunk (the realtime model: true)
slow_fast_gru: false    # coarser GRUs updated more often (the realtime model: true)
freeze_bn: true      # BatchNorm in eval mode during training (the official training)
loss_weights: null   # per update, first to last (null: the sequence loss's gamma 0.9)
