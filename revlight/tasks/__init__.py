"""Tasks: one module each, registered in the ``task`` registry, run as ``task=NAME``.

A task is a callable ``task(cfg: DictConfig)``: it reads the keys it needs, builds its
components through the registries and writes under ``cfg.output_dir``.
"""

from revlight.registry import Contract

#: The contract of the ``task`` kind, checked on every task the registry builds.
CONTRACT = Contract(
    "task(cfg: DictConfig) -> None or a dict of results; run by `python -m revlight task=NAME`.",
    callable,
    "a callable",
)
