"""What a trained MCN makes of different input points: completion or a guess from the image.

Runs one inference of a ``task=train_mcn`` checkpoint (``--ckpt``) per synthetic training
frame for each input source, with points drawn at random with probability ``--p`` from:

- ``proxies``: the sparse proxies it learnt from (``--sparse``), as distill feeds it;
- ``ground truth``: the exact disparity (occluded pixels included), everywhere;
- ``ground truth, no objects``: the same without the foreground objects' points;
- ``none``: no input point at all (the image alone).

and prints the D1 (Noc) of each output on the objects' pixels and on the rest, counting only
the pixels the sparse proxies leave empty (where the network has to complete). If the network
completes from points, the ground-truth inputs make the objects right; if it guesses from
the image, removing the objects' points costs as much as removing every point.

    python benchmarks/completion_inputs.py --ckpt outputs/table1_4k/mcn_r/checkpoints/last.ckpt \\
        --sparse outputs/table1_4k/bmw/proxies
"""

from __future__ import annotations

import argparse
from pathlib import Path


def main() -> None:
    import torch

    import revlight
    from revlight.completion.module import load_completion
    from revlight.consensus import pad_to_multiple, sample_points
    from revlight.data import io
    from revlight.metrics import DisparityMetrics

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ckpt", required=True, help="a task=train_mcn checkpoint")
    parser.add_argument("--sparse", required=True, help="folder of the sparse proxies, <id>.png")
    parser.add_argument("--p", type=float, default=0.05, help="input-point probability")
    parser.add_argument("--frames", type=int, default=20, help="first frames of the split")
    parser.add_argument("--split", default="training", help="synthetic split of the proxies")
    parser.add_argument("--root", default=None,
                        help="the synthetic dataset's folder (default: data=synth's root)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the point draws")
    args = parser.parse_args()
    split = Path(args.root or revlight.compose([]).data.root) / args.split
    sparse_dir = Path(args.sparse)
    names = sorted(p.name for p in sparse_dir.glob("*.png"))[: args.frames]
    if not names:
        raise SystemExit(f"{sparse_dir}: no <id>.png proxies")
    net = load_completion(args.ckpt)
    multiple = int(net.hparams_from_checkpoint.get("multiple", 64))
    torch.manual_seed(args.seed)
    sources = ("proxies", "ground truth", "ground truth, no objects", "none")
    metrics = {(s, r): DisparityMetrics(per_image=False) for s in sources
               for r in ("objects", "rest")}

    def load(path: Path) -> torch.Tensor:
        return torch.from_numpy(io.read_disparity(path))[None, None]

    for name in names:
        image = torch.from_numpy(io.read_image(split / "image_2" / name)).permute(2, 0, 1)[None]
        gt, gt_occ = (load(split / sub / name) for sub in ("disp_noc_0", "disp_occ_0"))
        proxy = load(sparse_dir / name)
        objects = torch.from_numpy(
            io.read_raw_image(split / "obj_map" / name, "object map") > 0)[None, None]
        empty = proxy <= 0
        inputs = {"proxies": proxy, "ground truth": gt_occ,
                  "ground truth, no objects": torch.where(objects, 0.0, gt_occ),
                  "none": torch.zeros_like(gt_occ)}
        for source, points in inputs.items():
            padded, sparse, (h, w) = pad_to_multiple(image, sample_points(points, args.p), multiple)
            with torch.no_grad():
                pred = net(padded, sparse)[-1][..., :h, :w]
            metrics[(source, "objects")].update(pred, gt, region=objects & empty)
            metrics[(source, "rest")].update(pred, gt, region=~objects & empty)
    print(f"{len(names)} frames of {split}, {Path(args.ckpt)}; input points drawn with p = {args.p}; "
          f"D1 Noc on the pixels {sparse_dir} leaves empty\n")
    print("| input points | objects D1 % | rest D1 % |")
    print("|:--|--:|--:|")
    for source in sources:
        obj, rest = (metrics[(source, r)].compute()["d1"] for r in ("objects", "rest"))
        print(f"| {source} | {obj:.2f} | {rest:.2f} |")


if __name__ == "__main__":
    main()
