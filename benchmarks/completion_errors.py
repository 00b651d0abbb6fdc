"""Where a completed proxy map goes wrong: on objects or not, where its input had a point or not.

Reads a folder of completed disparities (``--pred``: distill's ``consensus``, or any
``<id>.png`` maps), the sparse proxies the completion network learnt from (``--sparse``:
``task=proxies``' ``proxies``) and the synthetic training split's ground truth, and prints
the Noc D1 of the completed map and its density in four regions: foreground objects
(``obj_map > 0``) or the rest, each split into the pixels the sparse proxies label and those
they leave empty; and, of the wrong object pixels, the share whose disparity is too low
(the surface put too far away). A second table splits the objects' empty pixels by how much
of their object the sparse proxies label: an object they miss entirely can only be guessed
from the image, one they partly label can be completed from its labelled part.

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
    # the objects' empty pixels by their object's labelled share (of its Noc pixels)
    coverage_bins = ((0.0, 0.0), (0.0, 0.1), (0.1, 0.3), (0.3, 1.0))
    by_coverage = [DisparityMetrics(per_image=False) for _ in coverage_bins]
    objects_in_bin: list[list[tuple[int, float]]] = [[] for _ in coverage_bins]  # (pixels, disparity)

    def load(path: Path) -> torch.Tensor:
        return torch.from_numpy(io.read_disparity(path))[None, None]

    for name in names:
        pred, gt = load(pred_dir / name), load(split / "disp_noc_0" / name)
        sparse = load(sparse_dir / name) > 0
        labels = torch.from_numpy(
            io.read_raw_image(split / "obj_map" / name, "object map").astype(np.int64))[None, None]
        objects = labels > 0
        for region, mask in zip(regions, (objects & sparse, objects & ~sparse,
                                          ~objects & sparse, ~objects & ~sparse)):
            metrics[region].update(pred, gt, region=mask)
        wrong = objects & (gt > 0) & (pred > 0) & d1_outliers((pred - gt).abs(), gt)
        object_wrong += int(wrong.sum())
        too_low += int((pred[wrong] < gt[wrong]).sum())
        for label in labels[objects & (gt > 0)].unique().tolist():
            own = (labels == label) & (gt > 0)
            share = float((own & sparse).sum()) / float(own.sum())
            k = next(k for k, (lo, hi) in enumerate(coverage_bins)
                     if share == lo == hi or lo < share <= hi)
            by_coverage[k].update(pred, gt, region=own & ~sparse)
            objects_in_bin[k].append((int(own.sum()), float(gt[own].median())))
    print(f"{len(names)} frames of {pred_dir}, inputs {sparse_dir}\n")
    print("| region | pixels | density % | D1 % |")
    print("|:--|--:|--:|--:|")
    for region, metric in metrics.items():
        res = metric.compute()
        print(f"| {region} | {int(metric.pix_gt)} | {res['overlap']:.1f} | {res['d1']:.2f} |")
    print(f"\nwrong object pixels whose disparity is too low: {100 * too_low / max(object_wrong, 1):.1f}%")
    empty = sum(int(m.pix_gt) for m in by_coverage)
    print("\nThe objects' empty pixels, by the share of their object the inputs label:\n")
    print("| object labelled | objects | median pixels | median disparity | "
          "share of the empty object pixels % | density % | D1 % |")
    print("|:--|--:|--:|--:|--:|--:|--:|")
    for (lo, hi), metric, found in zip(coverage_bins, by_coverage, objects_in_bin):
        label = "none" if lo == hi else f"{100 * lo:.0f}-{100 * hi:.0f}%"
        if not found:
            print(f"| {label} | 0 | - | - | 0.0 | - | - |")
            continue
        res = metric.compute()
        pixels, disparity = np.median(np.array(found), axis=0)
        print(f"| {label} | {len(found)} | {pixels:.0f} | {disparity:.1f} | "
              f"{100 * int(metric.pix_gt) / max(empty, 1):.1f} | {res['overlap']:.1f} | {res['d1']:.2f} |")


if __name__ == "__main__":
    main()
