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
    import revlight
    from revlight.data import io

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pred", required=True, help="folder of completed maps, <id>.png")
    parser.add_argument("--sparse", required=True, help="folder of the sparse proxies, <id>.png")
    parser.add_argument("--split", default="training", help="synthetic split the maps are of")
    args = parser.parse_args()
    split = Path(revlight.compose([]).data.root) / args.split
    pred_dir, sparse_dir = Path(args.pred), Path(args.sparse)
    names = sorted(p.name for p in pred_dir.glob("*.png"))
    if not names:
        raise SystemExit(f"{pred_dir}: no <id>.png maps")
    regions = ("objects, labelled", "objects, empty", "rest, labelled", "rest, empty")
    wrong = dict.fromkeys(regions, 0)
    kept = dict.fromkeys(regions, 0)
    total = dict.fromkeys(regions, 0)
    too_low = object_wrong = 0
    for name in names:
        pred = io.read_disparity(pred_dir / name)
        sparse = io.read_disparity(sparse_dir / name) > 0
        gt = io.read_disparity(split / "disp_noc_0" / name)
        objects = io.read_raw_image(split / "obj_map" / name, "object map") > 0
        error = np.abs(pred - gt)
        bad = (error > 3) & (error > 0.05 * gt)
        valid = gt > 0
        for region, mask in zip(regions, (objects & sparse, objects & ~sparse,
                                          ~objects & sparse, ~objects & ~sparse)):
            mask &= valid
            total[region] += int(mask.sum())
            mask &= pred > 0
            kept[region] += int(mask.sum())
            wrong[region] += int((bad & mask).sum())
        m = objects & valid & (pred > 0) & bad
        object_wrong += int(m.sum())
        too_low += int((pred[m] < gt[m]).sum())
    print(f"{len(names)} frames of {pred_dir}, inputs {sparse_dir}\n")
    print("| region | pixels | density % | D1 % |")
    print("|:--|--:|--:|--:|")
    for region in regions:
        print(f"| {region} | {total[region]} | {100 * kept[region] / max(total[region], 1):.1f} "
              f"| {100 * wrong[region] / max(kept[region], 1):.2f} |")
    print(f"\nwrong object pixels whose disparity is too low: {100 * too_low / max(object_wrong, 1):.1f}%")


if __name__ == "__main__":
    main()
