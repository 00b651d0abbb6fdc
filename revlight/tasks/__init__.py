"""Tasks: one module each, registered in the ``task`` registry, run as ``task=NAME``.

A task is a callable ``task(cfg: DictConfig)``: it reads the keys it needs, builds its
components through the registries and writes under ``cfg.output_dir``.
"""
