"""The kinds of component and the built-in components, listed lazily as "module:Attr".

Nothing here is imported until it is built; ``python -m revlight task=list`` shows the table.
Add a built-in by writing its module and one line below, plus its config in ``conf/<kind>/``.
"""

#: kind -> where its contract is written (a revlight.registry.Contract beside the kind): what
#: its components receive and return. One registry per kind; the order is task=list's.
CONTRACTS: dict[str, str] = {
    "matcher": "revlight.matching.base:CONTRACT",
    "filter": "revlight.filters:CONTRACT",
    "completion": "revlight.completion:CONTRACT",
    "consensus": "revlight.consensus:CONTRACT",
    "backbone": "revlight.backbones:CONTRACT",
    "proxy": "revlight.proxies:CONTRACT",
    "dataset": "revlight.data.datasets:CONTRACT",
    "loss": "revlight.losses:CONTRACT",
    "logger": "revlight.loggers:CONTRACT",
    "task": "revlight.tasks:CONTRACT",
    "stage": "revlight.pipeline.contract:CONTRACT",
}

#: kind -> {name: "module:Attr"}: nothing here is imported until it is built.
BUILTINS: dict[str, dict[str, str]] = {
    "backbone": {
        "gwcnet": "revlight.backbones.gwcnet:GwcNet",
        "iresnet": "revlight.backbones.iresnet:IResNet",
        "psmnet": "revlight.backbones.psmnet:PSMNet",
        "raftstereo": "revlight.backbones.raftstereo:RAFTStereo",
        "stereodepth": "revlight.backbones.stereodepth:Stereodepth",
    },
    "completion": {
        "monoresmatch": "revlight.completion.monoresmatch:MonoResMatch",
    },
    "consensus": {
        "mean_variance": "revlight.consensus:Consensus",
    },
    "logger": {
        "csv": "revlight.loggers:csv",
        "mlflow": "revlight.loggers:mlflow",
        "none": "revlight.loggers:none",
        "tensorboard": "revlight.loggers:tensorboard",
        "wandb": "revlight.loggers:wandb",
    },
    "dataset": {
        "drivingstereo": "revlight.data.datasets.drivingstereo:DrivingStereo",
        "eth3d": "revlight.data.datasets.eth3d:ETH3D",
        "folder": "revlight.data.datasets.folder:Folder",
        "kitti2012": "revlight.data.datasets.kitti:KITTI2012",
        "kitti2015": "revlight.data.datasets.kitti:KITTI2015",
        "kitti_raw": "revlight.data.datasets.kitti_raw:KITTIRaw",
        "middlebury": "revlight.data.datasets.middlebury:Middlebury",
        "synth": "revlight.data.datasets.synth:Synth",
    },
    "filter": {
        "lrc": "revlight.filters.lrc:LeftRightCheck",
        "none": "revlight.filters.basic:KeepValid",
        "wild": "revlight.filters.wild:WILD",
    },
    "loss": {
        "photo": "revlight.losses:PhotoLoss",
        "proxy": "revlight.losses:ProxyLoss",
        "sequence": "revlight.losses:SequenceLoss",
    },
    "matcher": {
        "bm": "revlight.matching.bm:BlockMatcher",
        "sgm": "revlight.matching.sgm:SGM",
    },
    "proxy": {
        "gt": "revlight.proxies.gt:GroundTruthProxy",
        "lidar": "revlight.proxies.lidar:LidarProxy",
        "traditional": "revlight.proxies.traditional:TraditionalProxy",
    },
    "stage": {  # task=pipeline's stages (revlight.pipeline), in data-flow order by their `order`
        "proxies": "revlight.pipeline.builtin:PROXIES",
        "train_mcn": "revlight.pipeline.builtin:TRAIN_MCN",
        "distill": "revlight.pipeline.builtin:DISTILL",
        "train_stereo": "revlight.pipeline.builtin:TRAIN_STEREO",
        "test_proxies": "revlight.pipeline.builtin:TEST_PROXIES",
        "test_distill": "revlight.pipeline.builtin:TEST_DISTILL",
        "evaluate": "revlight.pipeline.builtin:EVALUATE",
    },
    "task": {
        "check_data": "revlight.tasks.check_data:check_data",
        "distill": "revlight.tasks.distill:distill",
        "evaluate": "revlight.tasks.evaluate:evaluate",
        "export": "revlight.tasks.export:export",
        "list": "revlight.tasks.list:list_components",
        "pipeline": "revlight.pipeline.task:pipeline",
        "predict": "revlight.tasks.predict:predict",
        "proxies": "revlight.tasks.proxies:proxies",
        "report": "revlight.tasks.report:report",
        "synth": "revlight.tasks.synth:synth",
        "train_mcn": "revlight.tasks.train_mcn:train_mcn",
        "train_stereo": "revlight.tasks.train_stereo:train_stereo",
    },
}
