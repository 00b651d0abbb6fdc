"""``task=proxies``: a proxy source over a dataset split, one 16-bit PNG per frame.

Writes ``output_dir/proxies/<id>.png`` (disparity x 256, 0 = no proxy) atomically; frames
whose file exists are kept (the run resumes) unless ``task.overwrite=true``. With
``task.right=true`` it also writes right-view proxies to ``output_dir/proxies_right/``, by
running the source on the mirrored and swapped pair. Where the dataset has ground truth,
the statistics of the paper's Table 1 (density, overlap, D1 and EPE on All and Noc) go to
``metrics.json`` / ``metrics.md`` and are printed.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import torch
from torch import Tensor
from torch.utils.data import DataLoader

from revlight.data import io
from revlight.data.module import dataset_from_config
from revlight.registry import build_from_config
from revlight.tasks.common import output_dir, progress, write_metrics

log = logging.getLogger("revlight")

TABLE1_COLUMNS = ("density", "overlap", "d1", "epe", "bad1", "bad3")


def resolve_device(name: str) -> torch.device:
    """``auto`` -> CUDA when available, else CPU; otherwise the named device."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def _to(batch: dict[str, Any], device: torch.device) -> dict[str, Any]:
    return {k: v.to(device) if isinstance(v, Tensor) else v for k, v in batch.items()}


def right_view(source: Any, batch: dict[str, Any]) -> Tensor:
    """Right-view proxies: the source on the mirrored, swapped pair, mirrored back."""
    swapped = {"left": batch["right"].flip(-1), "right": batch["left"].flip(-1),
               "meta": batch["meta"]}
    return source(swapped).flip(-1)


def generate(
    source: Any, dataset: Any, out: Path, overwrite: bool = False, right: bool = False,
    device: torch.device | None = None, num_workers: int = 0,
) -> dict[str, dict[str, float]] | None:
    """Write the proxies of every frame of ``dataset`` under ``out`` (resumable).

    Returns:
        Table 1 statistics per region when the dataset has ground truth, else None.
    """
    from revlight.metrics import RegionMetrics

    device = device or torch.device("cpu")
    folders = {"proxy": out / "proxies"} | ({"proxy_right": out / "proxies_right"} if right
                                             else {})
    metrics = RegionMetrics()
    has_gt = False
    loader = DataLoader(dataset, batch_size=1, num_workers=num_workers)
    done = skipped = 0
    empty: list[str] = []
    for batch in progress(loader, len(dataset), "proxies"):
        sample_id = batch["meta"]["id"][0]
        paths = {key: folder / f"{sample_id}.png" for key, folder in folders.items()}
        if not overwrite and all(p.is_file() for p in paths.values()):
            skipped += 1
        else:
            batch_dev = _to(batch, device)
            io.write_disparity(paths["proxy"], source(batch_dev)[0, 0].float().cpu().numpy())
            if right:
                proxy_right = right_view(source, batch_dev)
                io.write_disparity(paths["proxy_right"], proxy_right[0, 0].float().cpu().numpy())
            done += 1
        # measured as stored (1/256 px steps), so a resumed run reports the same figures
        proxy = torch.from_numpy(io.read_disparity(paths["proxy"]))[None, None]
        if not (proxy > 0).any():
            empty.append(sample_id)
        if "gt" in batch:
            has_gt = True
            metrics.update(proxy.float(), batch["gt"], gt_noc=batch.get("gt_noc"))
    log.info("proxies: %d written, %d kept from an earlier run, in %s", done, skipped,
             folders["proxy"])
    if empty:
        log.warning("%d frame(s) have no proxy at all (they will give no training signal): %s",
                    len(empty), ", ".join(empty[:10]) + (" ..." if len(empty) > 10 else ""))
    return metrics.compute() if has_gt else None


def proxies(cfg: Any) -> dict[str, dict[str, float]] | None:
    """The task: proxies of ``proxy`` (by default the ``matcher`` + ``filter``) over ``data``."""
    from revlight.metrics import format_table

    out = output_dir(cfg)
    source = build_from_config("proxy", cfg.proxy)
    dataset = dataset_from_config(cfg.data)
    results = generate(source, dataset, out, bool(cfg.task.overwrite), bool(cfg.task.right),
                       resolve_device(cfg.task.device), int(cfg.task.num_workers))
    print(f"proxies of {dataset.name} {dataset.split} ({len(dataset)} frames) in "
          f"{out / 'proxies'}")
    if results is not None:
        table = format_table(results, columns=TABLE1_COLUMNS)
        write_metrics(out, results, table)
        print(f"\n{table}")
    return results
