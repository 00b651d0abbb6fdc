"""One accelerator check: revlight's matchers, distillation and backbones on one GPU.

Rows, each timed after one warm-up run (the mean of ``--repeats`` runs, default 3; CUDA
synchronised around the timings), with the peak memory: ``torch.cuda.max_memory_allocated``
(reset before each row) over what was allocated at its start on CUDA, the growth of the
process's peak resident set (``ru_maxrss``) on the CPU (0 when an earlier row already reached
it):

1. BM/W (matcher ``bm`` + filter ``wild``, as ``benchmarks/matching.py``) on one synthetic
   frame at KITTI's size, 375 x 1242, max disparity 192, on ``--device``: seconds per frame
   and D1 Noc against the frame's ``disp_noc`` (on CUDA at this size the untimed warm-up
   includes the one-off ``torch.compile`` of WILD's APKR window loop, ``compile="auto"``);
2. SGM/L (``sgm`` + ``lrc``), the same frame and device;
3. OpenCV's StereoSGBM on the host CPU, the same frame: one ``compute`` (left view only) in
   ``STEREO_SGBM_MODE_SGBM_3WAY`` with revlight-opencv's settings (block 5, P1 = 8 * 3 * 25,
   P2 = 32 * 3 * 25, ...) and numDisparities 192: SGM/L's peer;
4. distillation of N = 50 MCN inferences on one 128 x 384 frame (the synthetic dataset's
   size), monoResMatch at width 1.0 with random weights, streamed
   (:class:`revlight.consensus.Consensus`) and disk-based (N single inferences, each written
   as a 16-bit PNG and read back: ``benchmarks/_common.py``'s ``disk_consensus``);
5. the four backbones: eval at 384 x 1280, batch 1, and one training step at 256 x 512,
   batch 2 (``benchmarks/_common.py``.s ``measure_backbone``);
6. with ``--authors DIR`` (a checkout of github.com/FilippoAleotti/Reversing), their PSMNet and
   Stereodepth beside ours, timed by the same ``measure_backbone``. Their code is imported from DIR at
   run time; their Stereodepth subclasses torchvision's ResNet, which is replaced by a small
   stand-in built on revlight's ResNet-18 when torchvision is missing; on the CPU their
   ``.cuda()`` calls are made no-ops.

The targets it checks: BM/W at KITTI's size at least 20x faster on one GPU than on the 2-core
CPU (its seconds a frame there when the target was set, ``CPU_BMW_SECONDS``, are recorded in
docs/benchmarks.md, "Traditional proxies"); SGM/L faster than StereoSGBM on the host CPU;
distillation at least 5x faster streamed than disk-based; each backbone at least as fast as
the authors' code on the same card. Then, unless ``--no-tests``, ``pytest -m cuda``.
The whole run is meant to take at most 8 minutes on one GPU.

``--tiny`` runs the same code paths at toy sizes (64 x 128 frames, max disparity 16, N = 4,
monoResMatch width 0.25, the backbones' eval at 64 x 128 batch 1), where the targets are not
checked. The authors' Stereodepth runs at that size too; their PSMNet does not (its spatial
pyramid pools fixed 64 x 64 windows of the 1/4 features, so H and W must be at least 256), so
its rows are left out there with a line saying so. The backbones' training steps take batch 2
there as well: at 64 x 128 PSMNet's pyramid pools a 1 x 1 map, which batch norm cannot train
on with batch 1.

    python benchmarks/device.py                                      # on a GPU
    python benchmarks/device.py --device cpu --tiny --no-tests       # on a CPU
    python benchmarks/device.py --smoke DIR       # the same, its rows also in DIR/device.json
"""

from __future__ import annotations

import contextlib
import importlib.util
import json
import math
import subprocess
import sys
import tempfile
import time
import types
from pathlib import Path

import cv2
import numpy as np
import torch
from torch import nn

sys.path.insert(0, str(Path(__file__).resolve().parent))  # also when imported from elsewhere
from _common import (BACKBONES, METHODS, ROOT, PeakMemory, apply_smoke,  # noqa: E402
                     benchmark_parser, disk_consensus, markdown_table, measure_backbone,
                     time_calls)

SIZES = {
    False: {"frame": (375, 1242), "max_disp": 192, "n": 50, "distill": (128, 384),
            "net_width": 1.0, "eval": (384, 1280), "train": (256, 512), "batch": 2},
    True: {"frame": (64, 128), "max_disp": 16, "n": 4, "distill": (64, 128),
           "net_width": 0.25, "eval": (64, 128), "train": (64, 128), "batch": 2},
}
#: BM/W at KITTI's size on the 2-core CPU (benchmarks/matching.py), s a frame, when the
#: target was set (docs/benchmarks.md, "Traditional proxies").
CPU_BMW_SECONDS = 1.56
AUTHORS = {"psmnet": "models.psm.network:PSMNet",
           "stereodepth": "models.monodepth2.network:MonoDepth2"}
AUTHORS_MINIMUM = {"psmnet": 256}  # their spatial pyramid pools fixed 64 x 64 windows at 1/4


def timed(fn, device: torch.device, repeats: int):
    """Seconds per call of ``fn()`` after one warm-up call, peak memory growth (MB), output."""
    memory = PeakMemory(device)
    sync = torch.cuda.synchronize if device.type == "cuda" else None
    seconds, out = time_calls(fn, repeats, sync)
    return seconds, memory.growth_mb(), out


def d1_noc(disparity: torch.Tensor, frame: dict) -> float:
    """D1 (%) of a B x 1 x H x W map against the frame's non-occluded ground truth."""
    from revlight.metrics import RegionMetrics

    device = disparity.device
    metrics = RegionMetrics(protocol="proxy").to(device)  # where the map has values
    metrics.update(disparity, frame["gt"].to(device), gt_noc=frame["gt_noc"].to(device))
    return float(metrics.compute()["noc"]["d1"])


def matching_rows(size: dict, device: torch.device, repeats: int, log) -> list[dict]:
    """Rows 1-3: BM/W and SGM/L on ``device``, StereoSGBM (3-way) on the host CPU."""
    import revlight
    from revlight.data.synth import render_frame
    from revlight.proxies.traditional import TraditionalProxy

    height, width = size["frame"]
    f = render_frame(10_000, height=height, width=width)
    as_image = lambda a: torch.from_numpy(a).permute(2, 0, 1)[None]  # noqa: E731
    frame = {"left": as_image(f["left"]), "right": as_image(f["right"]),
             "gt": torch.from_numpy(f["disp_occ"])[None, None],
             "gt_noc": torch.from_numpy(f["disp_noc"])[None, None]}
    on_device = {k: v.to(device) for k, v in frame.items()}
    rows = []
    for name, method in (("BM/W", "bm+wild"), ("SGM/L", "sgm+lrc")):
        log(name)
        matcher_cfg, filter_cfg = METHODS[method]
        matcher_cfg = {**matcher_cfg, "max_disp": size["max_disp"]}
        source = TraditionalProxy(revlight.build_from_config("matcher", matcher_cfg), filter_cfg)
        seconds, mb, proxy = timed(lambda: source(on_device), device, repeats)
        rows.append({"name": name, "device": str(device), "size": f"{height} x {width}",
                     "seconds": seconds, "peak_mb": mb, "d1_noc": d1_noc(proxy, frame)})
    log("StereoSGBM")
    # revlight-opencv's StereoSGBM settings; numDisparities as a user would set it for KITTI.
    area = 3 * 5**2
    sgbm = cv2.StereoSGBM_create(
        minDisparity=0, numDisparities=16 * math.ceil(size["max_disp"] / 16), blockSize=5,
        P1=8 * area, P2=32 * area, disp12MaxDiff=-1, preFilterCap=63, uniquenessRatio=10,
        speckleWindowSize=100, speckleRange=2, mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
    left, right = ((np.clip(f[v], 0, 1) * 255 + 0.5).astype(np.uint8) for v in ("left", "right"))
    seconds, mb, fixed = timed(lambda: sgbm.compute(left, right), torch.device("cpu"), repeats)
    disparity = np.where(fixed > 0, fixed.astype(np.float32) / 16, 0)
    rows.append({"name": "StereoSGBM", "device": f"host CPU ({cv2.getNumThreads()} threads)",
                 "size": f"{height} x {width}", "seconds": seconds, "peak_mb": mb,
                 "d1_noc": d1_noc(torch.from_numpy(disparity)[None, None], frame)})
    return rows


def distill_rows(size: dict, device: torch.device, repeats: int, log,
                 scratch: Path | None = None) -> list[dict]:
    """Row 4: the consensus of N inferences, streamed and disk-based (its PNGs in a temporary
    folder in ``scratch``; None: the system's)."""
    import revlight
    from revlight.consensus import Consensus
    from revlight.data.synth import render_frame

    torch.manual_seed(0)
    net = revlight.build("completion", "monoresmatch", width=size["net_width"]).to(device).eval()
    consensus = Consensus(n=size["n"], batch=10, gamma=3.0, p=0.05)
    height, width = size["distill"]
    f = render_frame(1000, height, width)
    image = torch.from_numpy(f["left"]).permute(2, 0, 1)[None].to(device)
    keep = np.random.default_rng(0).random(f["disp_noc"].shape) < 0.12  # a sparse proxy
    proxy = torch.from_numpy(np.where(keep, f["disp_noc"], 0))[None, None].to(device)
    where = f"{height} x {width}, N = {size['n']}, width {size['net_width']}"
    log("distill streamed")
    streamed = timed(lambda: consensus(net, image, proxy), device, repeats)
    log("distill disk-based")
    with tempfile.TemporaryDirectory(dir=scratch) as tmp:
        disk = timed(lambda: disk_consensus(net, consensus, image, proxy, Path(tmp)), device,
                     repeats)
    return [{"name": "distill streamed", "device": str(device), "size": where,
             "seconds": streamed[0], "peak_mb": streamed[1], "ratio": disk[0] / streamed[0]},
            {"name": "distill disk-based", "device": str(device), "size": where,
             "seconds": disk[0], "peak_mb": disk[1]}]


def torchvision_stand_in() -> dict[str, types.ModuleType]:
    """``torchvision.models`` with what monodepth2's encoder uses, on revlight's ResNet-18."""
    from revlight.backbones.stereodepth import ResNet18, ResNetBlock

    class ResNet(ResNet18):
        def __init__(self, block, layers, num_classes: int = 1000) -> None:
            super().__init__(3)
            self.inplanes = 64

        def _make_layer(self, block, planes: int, blocks: int, stride: int = 1) -> nn.Sequential:
            first, self.inplanes = block(self.inplanes, planes, stride), planes
            return nn.Sequential(first, *(block(planes, planes) for _ in range(blocks - 1)))

    def unavailable(*args, **kwargs):
        raise NotImplementedError("the torchvision stand-in has only the ResNet-18 class")

    resnet = types.ModuleType("torchvision.models.resnet")
    resnet.BasicBlock, resnet.Bottleneck = ResNetBlock, None  # ResNet-50 is never built
    models = types.ModuleType("torchvision.models")
    models.ResNet, models.resnet = ResNet, resnet
    for depth in (18, 34, 50, 101, 152):
        setattr(models, f"resnet{depth}", unavailable)
    vision = types.ModuleType("torchvision")
    vision.models = models
    return {"torchvision": vision, "torchvision.models": models,
            "torchvision.models.resnet": resnet}


def authors_classes(folder: Path) -> dict[str, type]:
    """The authors' network classes, imported from their checkout's ``stereo`` folder."""
    stereo = folder / "stereo"
    if not (stereo / "models").is_dir():
        raise FileNotFoundError(f"no {stereo / 'models'}")
    stand_in = importlib.util.find_spec("torchvision") is None
    if stand_in:
        sys.modules.update(torchvision_stand_in())
    sys.path.insert(0, str(stereo))
    try:
        classes = {}
        for name, target in AUTHORS.items():
            module, attr = target.split(":")
            classes[name] = getattr(importlib.import_module(module), attr)
        return classes
    finally:
        sys.path.remove(str(stereo))
        if stand_in:
            for key in ("torchvision", "torchvision.models", "torchvision.models.resnet"):
                sys.modules.pop(key, None)


class Authors(nn.Module):
    """An authors' network with our output contract (a list) and our loss weights."""

    def __init__(self, net: nn.Module, loss_weights: tuple[float, ...]) -> None:
        super().__init__()
        self.net, self.loss_weights = net, loss_weights

    def forward(self, left: torch.Tensor, right: torch.Tensor) -> list[torch.Tensor]:
        out = self.net(left, right)
        return list(out) if isinstance(out, (tuple, list)) else [out]


@contextlib.contextmanager
def measuring(net: nn.Module, cpu: bool):
    """``measure_backbone`` times ``net`` as it times ours (it builds through ``revlight.build``); on
    the CPU, ``Tensor.cuda`` is a no-op for the authors' constants."""
    import revlight

    build, cuda = revlight.build, torch.Tensor.cuda
    revlight.build = lambda *args, **kwargs: net
    if cpu:
        torch.Tensor.cuda = lambda self, *args, **kwargs: self
    try:
        yield
    finally:
        revlight.build, torch.Tensor.cuda = build, cuda


def backbone_rows(size: dict, device: torch.device, repeats: int, authors: Path | None,
                  log) -> list[dict]:
    """Rows 5-6: each backbone's eval and training step, the authors' beside ours."""
    import revlight

    classes, max_disp = {}, size["max_disp"]
    if authors is not None:
        try:
            classes = authors_classes(authors)
        except Exception as error:  # their code is optional: say why and go on
            print(f"authors' code from {authors} not imported: {type(error).__name__}: "
                  f"{error}")
    rows = []
    for name in BACKBONES:
        for owner in ("revlight", "authors") if name in classes else ("revlight",):
            for mode in ("eval", "train"):
                label = f"{'authors ' if owner == 'authors' else ''}{name} {mode}"
                log(label)
                shape = size["eval"] if mode == "eval" else size["train"]
                batch = 1 if mode == "eval" else size["batch"]
                if owner == "authors" and min(shape) < AUTHORS_MINIMUM.get(name, 0):
                    print(f"{label} not run: their network needs H and W >= "
                          f"{AUTHORS_MINIMUM[name]} (its pyramid pools 64 x 64 at 1/4), got "
                          f"{shape[0]} x {shape[1]}")
                    continue
                args = (name, mode, str(device), shape, batch, max_disp, repeats)
                try:
                    if owner == "revlight":
                        result = measure_backbone(*args)
                    else:
                        weights = revlight.build("backbone", name, max_disp=max_disp).loss_weights
                        net = Authors(classes[name]({"maxdisp": max_disp}), weights)
                        with measuring(net, device.type == "cpu"):
                            result = measure_backbone(*args)
                except Exception as error:
                    if owner == "revlight":
                        raise
                    print(f"{label} failed: {type(error).__name__}: {error}")
                    continue
                rows.append({"name": label, "device": str(device),
                             "size": f"{shape[0]} x {shape[1]}, B={batch}",
                             "seconds": result["seconds"], "peak_mb": result["memory_mb"],
                             "params": result["params"]})
    return rows


def checks(rows: list[dict], tiny: bool) -> None:
    """Each row's result and target columns, from the measurements."""
    by = {r["name"]: r for r in rows}
    verdict = lambda ok: "toy size" if tiny else ("yes" if ok else "NO")  # noqa: E731
    for r in rows:
        r["result"], r["target"] = "", ""
        if "d1_noc" in r:
            r["result"] = f"D1 Noc {r['d1_noc']:.2f} %"
    bmw, sgml, sgbm = by["BM/W"], by["SGM/L"], by["StereoSGBM"]
    goal = CPU_BMW_SECONDS / 20
    bmw["target"] = f"<= {goal:.3f} s (20x 2-core CPU): {verdict(bmw['seconds'] <= goal)}"
    sgml["target"] = f"< StereoSGBM: {verdict(sgml['seconds'] < sgbm['seconds'])}"
    stream = by["distill streamed"]
    stream["result"] = f"{stream['ratio']:.2f}x faster than disk-based"
    stream["target"] = f">= 5x: {verdict(stream['ratio'] >= 5)}"
    for r in rows:
        theirs = by.get(f"authors {r['name']}")
        if theirs is not None:
            r["result"] = f"{theirs['seconds'] / r['seconds']:.2f}x the authors' speed"
            r["target"] = f"<= authors': {verdict(r['seconds'] <= theirs['seconds'])}"


def table(rows: list[dict]) -> str:
    """The markdown table of every row."""
    return markdown_table(
        ("row", "device", "size", "s", "peak MB", "result", "target met"),
        [(r["name"], r["device"], r["size"], f"{r['seconds']:.4f}", f"{r['peak_mb']:.0f}",
          r["result"], r["target"]) for r in rows], "lllrrll")


def cuda_tests() -> str:
    """The summary line of ``pytest -q -m cuda``."""
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-m", "cuda"], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    lines = [line for line in done.stdout.splitlines() if line.strip()]
    return lines[-1] if lines else f"pytest exited with {done.returncode}: {done.stderr[-500:]}"


def main(argv: list[str] | None = None) -> None:
    parser = benchmark_parser(__doc__, "--device cpu --tiny --no-tests --out DIR/device.json")
    parser.add_argument("--device", default="cuda", help="cuda, cuda:1, ... or cpu")
    parser.add_argument("--tiny", action="store_true", help="toy sizes (for the CPU)")
    parser.add_argument("--repeats", type=int, help="timed runs after the warm-up "
                        "(default 3, 1 with --tiny)")
    parser.add_argument("--authors", type=Path, help="a checkout of FilippoAleotti/Reversing")
    parser.add_argument("--no-tests", action="store_true", help="skip pytest -m cuda")
    parser.add_argument("--out", type=Path, help="also write the rows as JSON there")
    args = parser.parse_args(argv)
    if apply_smoke(args, device="cpu", tiny=True, no_tests=True):
        args.out = args.smoke / "device.json"
    device = torch.device(args.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise SystemExit("no CUDA device; use --device cpu --tiny for the CPU path")
    if device.type == "cuda" and device.index is not None:
        torch.cuda.set_device(device)  # the authors' .cuda() calls go to the current device
    start = time.perf_counter()
    def log(row: str) -> None:
        print(f"[{time.perf_counter() - start:6.1f} s] {row}", file=sys.stderr, flush=True)

    size = SIZES[args.tiny]
    args.repeats = args.repeats or (1 if args.tiny else 3)
    rows = matching_rows(size, device, args.repeats, log)
    rows += distill_rows(size, device, args.repeats, log, args.smoke)
    rows += backbone_rows(size, device, args.repeats, args.authors, log)
    checks(rows, args.tiny)
    name = torch.cuda.get_device_name(device) if device.type == "cuda" else "CPU"
    print(f"torch {torch.__version__}, {name}, {torch.get_num_threads()} threads"
          f"{', toy sizes' if args.tiny else ''}\n")
    print(table(rows), flush=True)
    tests = None
    if not args.no_tests:
        log("pytest -m cuda")
        tests = cuda_tests()
        print(f"\npytest -m cuda: {tests}")
    elapsed = time.perf_counter() - start
    print(f"\nelapsed {elapsed:.1f} s")
    if elapsed > 480:
        print(f"warning: {elapsed:.0f} s is over the 480 s this check is meant to take")
    if args.out:
        args.out.write_text(json.dumps({"device": name, "tiny": args.tiny, "rows": rows,
                                        "tests": tests, "elapsed_s": elapsed}, indent=1))


if __name__ == "__main__":
    main()
