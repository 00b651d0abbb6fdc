# The stages of an experiment, each cached under a key of its inputs and resumable.
# Training lengths come from the dataset's schedule (data.schedule; the paper's protocol where
# the dataset gives none), so the same experiment runs on the embedded data and on KITTI.
name: pipeline          # registered task
stages: [proxies, train_mcn, distill, train_stereo, evaluate]  # any of these, run in this order
cache_dir: null         # where the stage folders live (null: output_dir); shared, experiments reuse each other's stages
supervision: consensus  # what train_stereo learns from: consensus, proxies, lidar, lidar_filtered, gt, photo
settings:               # per stage: a part of the config merged in for that stage only
  proxies: {}
  train_mcn:
    trainer:
      max_steps: ${oc.select:data.schedule.mcn_steps,-1}  # MCN training length
      max_epochs: ${oc.select:data.schedule.mcn_epochs,10}
    completion:
      width: ${oc.select:data.schedule.mcn_width,1.0}  # MCN channel multiplier (1.0: the paper's)
    task:
      p: ${oc.select:data.schedule.mcn_p,0.001}  # input-point probability while training (the paper: 1/1000)
      lr: ${oc.select:data.schedule.mcn_lr,1.0e-4}  # Adam's rate (the authors' code: 1e-4)
  distill: {}
  train_stereo:
    trainer:
      max_steps: ${oc.select:data.schedule.stereo_steps,-1}  # stereo training length
      max_epochs: ${oc.select:data.schedule.stereo_epochs,11}  # the authors' PSMNet: 11 epochs
    task:
      crop: ${oc.select:data.schedule.stereo_crop,null}  # null: data.loader.crop
      lr_milestones: ${oc.select:data.schedule.stereo_milestones,[8]}  # halve the rate after these epochs
  evaluate:
    data:
      split: ${oc.select:data.schedule.test_split,testing}  # evaluate on the held-out split
