# The stages of an experiment, each cached under a key of its inputs and resumable.
# Training lengths come from the schedule group (schedule.*: the one the dataset config picks,
# conf/schedule/), so the same experiment runs on the embedded data and on KITTI.
name: pipeline          # registered task
stages: [proxies, train_mcn, distill, train_stereo, evaluate]  # any of these, test_proxies, test_distill (Table 1 on the test data) and plugins' stages (task=list shows them), run in data-flow order
cache_dir: null         # where the stage folders live (null: output_dir); shared, experiments reuse each other's stages
supervision: consensus  # what train_stereo learns from: consensus, proxies, lidar, lidar_filtered, gt, photo, or a plugin stage's labels (revlight-opencv's inpainted)
settings:               # per stage: a part of the config merged in for that stage only
  proxies: {}
  train_mcn:
    trainer:
      max_steps: ${schedule.mcn_steps}  # MCN training length
      max_epochs: ${schedule.mcn_epochs}
    completion:
      width: ${schedule.mcn_width}  # MCN channel multiplier
    task:
      crop: ${schedule.mcn_crop}  # null: data.loader.crop
      lr: ${schedule.mcn_lr}  # Adam's rate
  distill: {}
  train_stereo:
    trainer:
      max_steps: ${schedule.stereo_steps}  # stereo training length
      max_epochs: ${schedule.stereo_epochs}
    task:
      crop: ${schedule.stereo_crop}  # null: data.loader.crop
      lr_milestones: ${schedule.stereo_milestones}  # halve the rate after these epochs
  test_proxies:
    data:
      split: ${schedule.test_split}  # the held-out split (test_data=NAME: that dataset instead)
  test_distill:
    data:
      split: ${schedule.test_split}
  evaluate:
    data:
      split: ${schedule.test_split}  # evaluate on the held-out split (test_data=NAME: that dataset instead)
