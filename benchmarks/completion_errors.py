"""Where a completed proxy map goes wrong: on objects or not, where its input had a point or not.

Reads a folder of completed disparities (``--pred``: distill's ``consensus``, or any
``<id>.png`` maps), the sparse proxies the completion network learnt from (``--sparse``:
``task=proxies``' ``proxies``) and the synthetic training split's ground truth, and prints
the Noc D1 of the completed map and its density in four regions: foreground objects
(``obj_map > 0``) or the rest, each split into the pixels the sparse proxies label and those
they leave empty; and, of the wrong object pixels, the share whose disparity is too low
(the surface put too far away).

    python benchmarks/completion_errors.py --pred outputs/table1_4k/distill_r/consensus \\
        --sparse outputs/table1_4k/bmw/proxies
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def main() -> None:
    import torch

    import revlight
    from revlight.data import io
    from revlight.metrics import DisparityMetrics, d1_outliers

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pred", required=True, help="folder of completed maps, <id>.png")
    parser.add_argument("--sparse", required=True, help="folder of the sparse proxies, <id>.png")
    parser.add_argument("--split", default="training", help="synthetic split the maps are of")
    parser.add_argument("--root", default=None,
                        help="the synthetic dataset's folder (default: data=synth's root)")
    args = parser.parse_args()
    split = Path(args.root or revlight.compose([]).data.root) / args.split
    pred_dir, sparse_dir = Path(args.pred), Path(args.sparse)
    names = sorted(p.name for p in pred_dir.glob("*.png"))
    if not names:
        raise SystemExit(f"{pred_dir}: no <id>.png maps")
    regions = ("objects, labelled", "objects, empty", "rest, labelled", "rest, empty")
    # Pooled over all pixels: each region's share of the Noc pixels differs from frame to frame.
    metrics = {region: DisparityMetrics(per_image=False) for region in regions}
    too_low = object_wrong = 0

    def load(path: Path) -> torch.Tensor:
        return torch.from_numpy(io.read_disparity(path))[None, None]

    for name in names:
        pred, gt = load(pred_dir / name), load(split / "disp_noc_0" / name)
        sparse = load(sparse_dir / name) > 0
        objects = torch.from_numpy(
            io.read_raw_image(split / "obj_map" / name, "object map") > 0)[None, None]
        for region, mask in zip(regions, (objects & sparse, objects & ~sparse,
                                          ~objects & sparse, ~objects & ~sparse)):
            metrics[region].update(pred, gt, region=mask)
        wrong = objects & (gt > 0) & (pred > 0) & d1_outliers((pred - gt).abs(), gt)
        object_wrong += int(wrong.sum())
        too_low += int((pred[wrong] < gt[wrong]).sum())
    print(f"{len(names)} frames of {pred_dir}, inputs {sparse_dir}\n")
    print("| region | pixels | density % | D1 % |")
    print("|:--|--:|--:|--:|")
    for region, metric in metrics.items():
        res = metric.compute()
        print(f"| {region} | {int(metric.pix_gt)} | {res['overlap']:.1f} | {res['d1']:.2f} |")
    print(f"\nwrong object pixels whose disparity is too low: {100 * too_low / max(object_wrong, 1):.1f}%")


if __name__ == "__main__":
    main()
