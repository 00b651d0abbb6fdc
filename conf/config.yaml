# revlight's defaults list. Every group is a registry kind (its options are registered
# names) or trainer/logger/...; an experiment (+experiment=NAME) overrides what it needs.
# conf/base/ holds what the options of a group share (not options themselves).
defaults:
  - task: list        # what to run: task=list shows every registered component
  - schedule: paper   # the pipeline's training lengths: paper, synth, kitti_raw (before data: a dataset config picks its own)
  - data: synth       # dataset: the embedded synthetic one unless data=kitti2015, ...
  - matcher: bm       # traditional stereo matcher: bm (census block matching), sgm, opencv_sgbm, ...
  - filter: wild      # confidence filter of the matcher's disparities: wild (BM/W), lrc (SGM/L), none
  - completion: monoresmatch  # monocular completion network (MCN)
  - consensus: arc    # consensus distillation: arc (the paper's), rc, ac, r, plain (Table 1 rows)
  - proxy: traditional  # proxy source: traditional (matcher + filter), lidar, gt, ...
  - loss: default     # stereo training loss: default (the network's own, else proxy), proxy (smooth L1 on proxies), sequence, photo (PHOTO baseline)
  - trainer: default  # Lightning Trainer arguments
  - logger: csv       # training logger: csv, tensorboard, wandb, mlflow, none
  - callbacks: default  # training callbacks: best checkpoint, learning-rate monitor, ...
  - optimizer: default  # optimiser of the trainings: default (the network's own, else the authors' Adam), adam, adamw, sgd
  - scheduler: default  # learning-rate schedule: default (the network's own, else the authors' multistep), multistep, cosine, onecycle, none
  - backbone: null    # deep stereo network (after the groups whose default is the network's own)
  - _self_
  - debug: null       # debug=tiny: any command shrunk to a minute or two on a CPU (conf/debug/)
  - optional debug/data@data: ${debug}_${data}  # its part for the chosen dataset (conf/debug/data/)
  - optional debug/backbone@backbone: ${debug}_${backbone}  # its part for the chosen network (conf/debug/backbone/)

output_dir: ${hydra:runtime.output_dir}  # where a task writes its files
seed: 0  # seed of every random draw
debug_mode: null  # set by debug=NAME
experiment_name: null  # set by +experiment=NAME (names the pipeline's final table)
test_data: null  # dataset config the pipeline evaluates on (null: data, at schedule.test_split)
proxies: null  # folder of proxy disparities (<id>.png) a task reads
predictions: null  # folder of predicted disparities (<id>.png) to evaluate
ckpt: null  # checkpoint a task loads
init_ckpt: null  # weights a training starts from (fine-tuning: a revlight or the authors' checkpoint)
ckpt_path: null  # checkpoint a training resumes from when its own last.ckpt does not exist
left: null  # left image file (task=predict on one pair)
right: null  # right image file (task=predict on one pair)
sweep_dir: null  # a multirun's sweep folder (task=report)
viz:
  max_disp: null  # top of the pictures' disparity scale, px (null: the network's max_disp, else the dataset's)

hydra:
  run:
    # one folder per run: output_dir=X when given (its .hydra/ and revlight.log beside the
    # outputs), else outputs/<task>/<time>; task=list writes nothing (revlight/_hydra.py)
    dir: ${revlight.run_dir:${task.name},${hydra.overrides.task},outputs/${task.name}/${now:%Y-%m-%d_%H-%M-%S}}
  output_subdir: ${revlight.record_dir:${task.name}}  # the run's config and overrides: .hydra
  sweep:
    dir: multirun/${task.name}/${now:%Y-%m-%d_%H-%M-%S}  # one folder per sweep
    subdir: ${hydra.job.num}  # one subfolder per job of the sweep
  job:
    name: revlight  # names Hydra's log file
    chdir: false  # tasks write under output_dir; the working directory stays put
  help:
    app_name: revlight  # python -m revlight --help
  job_logging:
    handlers:
      console:
        stream: ext://sys.stderr  # logs to stderr; stdout holds what a task prints
      file:
        delay: true  # opened on the first line it logs: none for a task that writes nothing
    root:
      handlers: ${revlight.log_handlers:${task.name}}
