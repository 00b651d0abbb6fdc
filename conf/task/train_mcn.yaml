# Train the monocular completion network on proxies=DIR (the sparse D' of task=proxies).
# Its length is the trainer's: trainer.max_steps=..., trainer.max_epochs=...
name: train_mcn      # registered task
p: ${oc.select:schedule.mcn_p,0.05}  # probability of each proxy point being an input point per step: the schedule's (the authors' code: input_points 0.95 drops 95%; the paper's text: 1/1000)
random_sampling: ${oc.select:consensus.random_sampling,true}  # R: false feeds all the proxies (MCN without R)
proxies_right: null  # right-view proxies (<id>.png; task=proxies task.right=true), needed by views=authors (the pipeline sets it)
views: authors       # training views: authors (the code: with p flip_p the right image is the reference, with the right-view proxies), mirror (the paper's text: the pair mirrored without swapping), none
flip_p: 0.25         # probability of a right-view sample (views=authors) or of a mirrored pair (views=mirror)
batch_size: null     # training batch (null: data.loader.batch_size)
crop: null           # training crop [height, width], multiples of 64 (null: data.loader.crop)
size: ${oc.select:data.mcn_size,null}  # [height, width] frames are resized to before the crop (the dataset's data.mcn_size: KITTI 384 x 1280, as the authors' code); null: as they are
lr: 1.0e-4           # Adam's learning rate (the authors' code)
lr_shares: [0.6, 0.8]  # shares of the run's steps at which the rate is multiplied by lr_factor (the stereo training's task.lr_milestones are epochs)
lr_factor: 0.5       # halved at each milestone
photo_weight: 1.0    # weight of image reconstruction (0: proxies only)
smooth_weight: 0.01  # weight of edge-aware smoothness
smoothness: raw      # raw: |dx d w_x + dy d w_y| of the disparities in pixels (the code); normalised: monodepth2's, of d / mean(d), terms apart
berhu_max: all       # berHu's c = 0.2 x the largest error over: all pixels, those without proxies counting their prediction (the code); valid: the proxy pixels only
right_proxy: true    # berHu of the right head against the right-view proxies (the code); false: the right head learns from images only
val_frames: 8        # training frames whose MCN accuracy is validated against ground truth (0: none)
val_p: ${oc.select:consensus.p,0.05}  # input-point probability of the validation inference
viz_every: 500      # steps between sample sheets sent to loggers that take images (0: none)
checkpoint_every: 100  # steps between checkpoints (checkpoints/last.ckpt)
resume: true         # continue from checkpoints/last.ckpt when it exists
num_workers: null    # loader processes (null: data.loader.num_workers)
channels_last: true  # on the CPU: weights and images channels-last, the layout its few-channel convolutions run fastest in (same numbers up to float-sum order)
