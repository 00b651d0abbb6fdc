"""What the scripts in ``benchmarks/`` share, each written once.

- The command line: :func:`benchmark_parser` (every script's ``--smoke DIR``: every row at toy
  size, in seconds, with toy inputs made in DIR), :func:`apply_smoke`, :func:`require`,
  :func:`set_threads`.
- Measurements in child processes, so that each one's peak memory is its own:
  :func:`run_children` in the parent (:func:`run_children_at_once`: side by side),
  :func:`answer_child` in the child; jobs and results
  travel as JSON; a failed child raises :class:`ChildError` with its stderr.
- Peak memory: :class:`PeakMemory`, the growth of the process's peak resident set
  (``ru_maxrss``) over a baseline on the CPU, as every figure in docs/benchmarks.md was
  measured; of ``torch.cuda.max_memory_allocated`` on CUDA.
- Timing: :func:`time_calls`, one warm-up call, then the mean of timed calls.
- The synthetic dataset through revlight's dataset class (:func:`synth_dataset`), and the toy
  inputs of ``--smoke``: :func:`smoke_data`, :func:`smoke_proxies`, :func:`smoke_mcn`,
  :func:`smoke_stereo`.
- Markdown tables: :func:`markdown_table`.
- What several scripts measure, so that no script imports another: the MCN's and PSMNet's
  training steps at the main job's sizes (:data:`SIZES`, :func:`mcn_step`,
  :func:`psmnet_step`, :func:`counted`), a backbone's eval or training step
  (:func:`measure_backbone`), the disk-based consensus (:func:`disk_consensus`) and the
  matcher + filter pairs of ``matching.py`` (:data:`METHODS`).

Scripts import it as ``from _common import ...`` (Python puts a script's own folder first on
the import path), and nothing else of this folder.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

from revlight.tables import markdown_table  # noqa: F401  (the scripts' one table writer)

#: The repository's root.
ROOT = Path(__file__).resolve().parents[1]

def _tiny_synth() -> dict[str, int]:
    """The synthetic dataset of ``debug=tiny`` (conf/debug/data/tiny_synth.yaml): its frame
    counts and size, the one place they live."""
    import yaml

    part = yaml.safe_load((ROOT / "conf" / "debug" / "data" / "tiny_synth.yaml").read_text())
    return {key: int(part[key]) for key in ("n_train", "n_test", "height", "width")}


#: The toy synthetic dataset of ``--smoke``: ``debug=tiny``'s, 2 training and 1 testing frames
#: of 64 x 128 (the arguments of the ``synth`` dataset, see :func:`synth_dataset`).
SMOKE_PARAMS = _tiny_synth()
#: The overrides of a task on it (with ``data.root``, see :func:`smoke_data`): ``debug=tiny``
#: (conf/debug/tiny.yaml: its frames, crop, one step, width 0.25, N = 2, no logger files).
SMOKE_DATA = ("debug=tiny",)

#: The hidden flag a script's child process is started with (its jobs as JSON).
CHILD_FLAG = "--child"


# -- the command line ------------------------------------------------------------------------

def benchmark_parser(doc: str, smoke: str = "", children: bool = False) -> argparse.ArgumentParser:
    """The argument parser every benchmark starts from.

    Args:
        doc: the script's docstring; its first line is the parser's description.
        smoke: what the script's ``--smoke`` runs, for its help text.
        children: add the hidden ``--child JOBS`` flag of :func:`answer_child`.

    Returns:
        A parser with ``--smoke DIR`` (None when not given), and ``--child`` if asked for.
    """
    parser = argparse.ArgumentParser(description=doc.strip().splitlines()[0])
    parser.add_argument(
        "--smoke", type=Path, metavar="DIR", default=None,
        help="a smoke run: every row at toy size in seconds, toy inputs and outputs under DIR "
             "(the size options are ignored; its figures mean nothing)"
             + (f"; {smoke}" if smoke else ""))
    if children:
        parser.add_argument(CHILD_FLAG, default=None, help=argparse.SUPPRESS)
    return parser


def apply_smoke(args: argparse.Namespace, **toy: Any) -> bool:
    """With ``--smoke``, set ``args``' options to their toy values and create the smoke folder.

    Args:
        args: the parsed arguments.
        **toy: option name (as in ``args``) -> its value in a smoke run.

    Returns:
        Whether this is a smoke run.
    """
    if args.smoke is None:
        return False
    args.smoke = args.smoke.resolve()
    args.smoke.mkdir(parents=True, exist_ok=True)
    for name, value in toy.items():
        if not hasattr(args, name):
            raise AttributeError(f"no option {name!r} to set for --smoke")
        setattr(args, name, value)
    return True


def require(parser: argparse.ArgumentParser, args: argparse.Namespace, *names: str) -> None:
    """Fail as argparse does when an option a measurement needs is missing (``--smoke`` makes
    its own inputs, so these options are not ``required=True``)."""
    missing = [name for name in names if getattr(args, name) is None]
    if missing and args.smoke is None:
        flags = ", ".join("--" + name.replace("_", "-") for name in missing)
        parser.error(f"the following arguments are required: {flags} (or --smoke DIR)")


def set_threads(threads: int | None) -> None:
    """Run as ``python -m revlight`` runs (:func:`revlight.app.process_settings`: denormals
    flushed, freed memory kept), and set torch's intra-op threads and OpenCV's (where it is
    installed), so that OpenCV's parallel modes (StereoSGBM's MODE_SGBM_3WAY) run on as many
    threads as revlight (None: leave both at their defaults, one a core)."""
    from revlight.app import process_settings

    process_settings()
    if threads:
        import torch

        torch.set_num_threads(threads)
        try:
            import cv2
        except ImportError:
            return
        cv2.setNumThreads(threads)


# -- child processes -------------------------------------------------------------------------

class ChildError(RuntimeError):
    """A measurement's child process failed; the message gives its command and stderr."""


def run_child(script: str | Path, jobs: Sequence[dict]) -> list[Any]:
    """Run ``python script --child JOBS`` and return the results it printed.

    Args:
        script: the benchmark script (its ``main`` calls :func:`answer_child` for ``--child``).
        jobs: keyword arguments of the script's measurement function, one dict a measurement
            (JSON-serialisable).

    Returns:
        One result a job, in order: the JSON list on the child's last line of stdout.

    Raises:
        ChildError: the child exited with an error, or printed no result; with its stderr.
    """
    command = [sys.executable, str(script), CHILD_FLAG, json.dumps(list(jobs))]
    done = subprocess.run(command, capture_output=True, text=True)
    shown = " ".join(command[:2]) + f" {CHILD_FLAG} '{json.dumps(list(jobs))}'"
    if done.returncode != 0:
        raise ChildError(f"{shown} exited with {done.returncode}; its stderr:\n"
                         f"{done.stderr[-6000:]}")
    lines = [line for line in done.stdout.splitlines() if line.strip()]
    try:
        results = json.loads(lines[-1])
    except (IndexError, json.JSONDecodeError):
        raise ChildError(f"{shown} printed no JSON result; its stdout:\n{done.stdout[-2000:]}\n"
                         f"its stderr:\n{done.stderr[-4000:]}") from None
    if not isinstance(results, list) or len(results) != len(jobs):
        raise ChildError(f"{shown} printed {results!r}, not one result for each of its "
                         f"{len(jobs)} jobs")
    return results


def run_children(script: str | Path, jobs: Iterable[dict], together: bool = False) -> Iterator[Any]:
    """Each job measured in a child process of its own (so that its peak memory is its own).

    Args:
        script: the benchmark script, see :func:`run_child`.
        jobs: the measurements' keyword arguments.
        together: all jobs in one child process (smoke runs: saves a process start a job;
            the memory figures are then not each job's own).

    Yields:
        Each job's result, in order, as soon as its child has finished.
    """
    jobs = list(jobs)
    if together:
        yield from run_child(script, jobs)
        return
    for job in jobs:
        yield run_child(script, [job])[0]


def run_children_at_once(script: str | Path, jobs: Sequence[dict]) -> list[Any]:
    """Each job in a child process of its own, all of them running at the same time (what
    the machine's cores do side by side); their results in order, see :func:`run_child`."""
    import concurrent.futures

    jobs = list(jobs)
    with concurrent.futures.ThreadPoolExecutor(len(jobs)) as pool:
        return list(pool.map(lambda job: run_child(script, [job])[0], jobs))


def answer_child(spec: str, measure: Callable[..., Any]) -> None:
    """The child's side of :func:`run_child`: run ``measure(**job)`` for each job in ``spec``
    (the JSON of ``--child``) and print the list of results as JSON on one line."""
    jobs = json.loads(spec)
    results = [measure(**job) for job in jobs]
    print(json.dumps(results), flush=True)


# -- peak memory and time --------------------------------------------------------------------

class PeakMemory:
    """The growth of this process's peak memory since this object was made, in MiB.

    On the CPU: of the peak resident set (``getrusage(RUSAGE_SELF).ru_maxrss``, KiB on
    Linux), which only grows, so a row reaching no new peak reads 0. On CUDA: the peak
    statistics are reset when the object is made, and the growth is
    ``torch.cuda.max_memory_allocated`` over what was allocated then.

    Make it at the baseline (inputs and network built, nothing run), then call
    :meth:`growth_mb` after the measured runs.

    Args:
        device: the device whose memory is measured (``cpu``, ``cuda``, ``cuda:1``, ...).
    """

    def __init__(self, device: Any = "cpu") -> None:
        import torch

        self.device = torch.device(device)
        self.cuda = self.device.type == "cuda"
        if self.cuda:
            torch.cuda.synchronize(self.device)
            torch.cuda.reset_peak_memory_stats(self.device)
            self.base = torch.cuda.memory_allocated(self.device) / 2**20
        else:
            self.base = self.peak_mb()

    def peak_mb(self) -> float:
        """The process's peak so far (MiB): resident set on the CPU, allocated on CUDA."""
        if self.cuda:
            import torch

            return torch.cuda.max_memory_allocated(self.device) / 2**20
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    def growth_mb(self) -> float:
        """The peak's growth over the baseline (MiB), at least 0."""
        return max(self.peak_mb() - self.base, 0.0)


def time_calls(fn: Callable[[], Any], runs: int = 1,
               sync: Callable[[], None] | None = None) -> tuple[float, Any]:
    """Seconds per call of ``fn``: one untimed warm-up call, then ``runs`` calls timed together.

    Args:
        fn: the measured work.
        runs: timed calls after the warm-up.
        sync: called after the warm-up and after the timed calls (``torch.cuda.synchronize``
            on CUDA, so that the timings hold the device's work).

    Returns:
        (mean seconds per timed call, the last call's result).
    """
    out = fn()  # warm-up: lazy imports, the allocator, oneDNN primitives, compilations
    if sync is not None:
        sync()
    start = time.perf_counter()
    for _ in range(runs):
        out = fn()
    if sync is not None:
        sync()
    return (time.perf_counter() - start) / runs, out


# -- data ------------------------------------------------------------------------------------

def synth_root() -> Path:
    """The synthetic dataset's folder in the ``data=synth`` config (``$REVLIGHT_DATA/synth``,
    ``data/synth`` by default)."""
    import revlight

    return Path(revlight.compose([]).data.root)


def synth_dataset(split: str = "training", root: str | Path | None = None,
                  limit: int | None = None, generate: bool = False, **params: Any) -> Any:
    """A split of the synthetic dataset, read by revlight's dataset class.

    ``revlight.build("dataset", "synth", ...)``: samples in the batch contract (``left``,
    ``right``, ``gt``, ``gt_noc``, ``obj``, ``meta``, ...); ``dataset.frames[i]`` holds the
    files. It imports neither Hydra nor Lightning, so that a measuring child process holds
    what it held before the dataset class read its frames.

    Args:
        split: ``training`` or ``testing``.
        root: the dataset's folder (None: :func:`synth_root`; a measuring child should be
            given it).
        limit: the first frames only (None: all).
        generate: generate the dataset with ``params`` when the folder lacks it or holds
            other parameters. False reads what is there: a dataset of other parameters
            (``data/synth_rich``) is not rendered again.
        **params: the dataset's parameters (``n_train``, ``height``, ... :data:`SMOKE_PARAMS`;
            default: the embedded dataset's), what ``generate`` makes.

    Returns:
        The :class:`revlight.data.datasets.kitti.Synth` split.
    """
    import revlight

    root = synth_root() if root is None else root
    return revlight.build("dataset", "synth", root=str(root), split=split, limit=limit,
                          generate=generate, **params)


def by_id(dataset: Any) -> dict[str, int]:
    """Sample id (``000000_10``, the stem of proxy and prediction files) -> dataset index."""
    return {frame.id: index for index, frame in enumerate(dataset.frames)}


def smoke_root(folder: Path) -> Path:
    """The folder of ``--smoke``'s toy dataset in the smoke folder ``folder``."""
    return Path(folder) / "synth"


def smoke_data(folder: Path) -> list[str]:
    """The data overrides of ``--smoke``'s toy dataset in :func:`smoke_root` (generated there
    by the first task that reads it, or by ``synth_dataset(..., generate=True,
    **SMOKE_PARAMS)``)."""
    return [*SMOKE_DATA, f"data.root={smoke_root(folder)}"]


def run_task(overrides: Sequence[str]) -> Any:
    """Run one revlight task in this process, as ``python -m revlight <overrides>`` does."""
    import revlight
    from revlight.app import run

    return run(revlight.compose(list(overrides)))


def smoke_proxies(folder: Path, source: str = "bmw", frames: int = 2) -> Path:
    """Toy proxies of both views: ``task=proxies`` on the toy dataset's training frames.

    Args:
        folder: the smoke folder (the toy dataset is ``folder/synth``).
        source: ``bmw`` (BM/W, the defaults) or ``sgml`` (SGM/L).
        frames: the first frames.

    Returns:
        ``folder/source``, holding ``proxies/`` and ``proxies_right/``.
    """
    method = {"bmw": [], "sgml": ["matcher=sgm", "filter=lrc"]}[source]
    out = Path(folder) / source
    run_task(["task=proxies", *smoke_data(folder), "data.split=training", f"data.limit={frames}",
              *method, "task.right=true", f"output_dir={out}"])
    return out


def smoke_mcn(folder: Path, proxies: Path, frames: int = 2) -> Path:
    """A toy MCN: ``task=train_mcn`` for 1 step at width 0.25 on ``proxies`` (a
    :func:`smoke_proxies` folder); returns its ``last.ckpt``."""
    out = Path(folder) / "mcn"
    run_task(["task=train_mcn", *smoke_data(folder), "data.split=training",
              f"data.limit={frames}", f"proxies={Path(proxies) / 'proxies'}",
              f"task.proxies_right={Path(proxies) / 'proxies_right'}", "task.val_frames=0",
              f"output_dir={out}"])
    return out / "checkpoints" / "last.ckpt"


def smoke_stereo(folder: Path, proxies: Path, backbone: str = "stereodepth",
                 frames: int = 2) -> Path:
    """A toy stereo network: ``task=train_stereo`` for 1 step on 64 x 128 crops of the toy
    frames with ``proxies`` (a :func:`smoke_proxies` folder); returns its ``last.ckpt``."""
    out = Path(folder) / backbone
    run_task(["task=train_stereo", f"backbone={backbone}", *smoke_data(folder),
              "data.split=training", f"data.limit={frames}",
              f"proxies={Path(proxies) / 'proxies'}", f"output_dir={out}"])
    return out / "checkpoints" / "last.ckpt"


# -- what several scripts measure ------------------------------------------------------------
# Shared here so that no script imports another: the MCN's and PSMNet's training steps at the
# main job's sizes (rates.py, mcn_parts.py), a backbone's eval or training step
# (backbones.py, device.py), the disk-based consensus (consensus.py, device.py) and the
# matcher + filter pairs of matching.py (device.py).

#: The main job's sizes: frames (the consensus reads them whole), the MCN's training crop and
#: width, the stereo crop, max disparity, consensus N and its batch.
SIZES = {"frame": (128, 384), "mcn_crop": (128, 192), "width": 0.25, "crop": (64, 192),
         "max_disp": 64, "n": 50, "batch": 10}
SMOKE_SIZES = {"frame": (64, 128), "mcn_crop": (64, 64), "width": 0.25, "crop": (64, 64),
               "max_disp": 16, "n": 2, "batch": 2}


def counted(fn: Callable[[], object]) -> float:
    """GFLOP of one call of ``fn``."""
    from torch.utils.flop_counter import FlopCounterMode

    with FlopCounterMode(display=False) as counter:
        fn()
    return counter.get_total_flops() / 1e9


def psmnet_step(size: dict) -> Callable[[], None]:
    """PSMNet's training step on the stereo crop, batch 2, Adam as the trainings build it."""
    import torch

    import revlight
    from revlight.optim import build_optimizer

    h, w = size["crop"]
    net = revlight.build("backbone", "psmnet", max_disp=size["max_disp"]).train()
    pair = torch.rand(2, 3, h, w), torch.rand(2, 3, h, w)
    optimizer = build_optimizer(net.parameters(), None, 1e-4)

    def step() -> None:
        optimizer.zero_grad()
        sum(o.abs().mean() for o in net(*pair)).backward()
        optimizer.step()

    return step


def frames(size: dict, batch: int, generator: Any, key: str = "frame") -> dict:
    """A batch of random frames (of ``size[key]``) with proxies of ~15% density, as the MCN
    trains on."""
    import torch

    h, w = size[key]

    def proxy() -> torch.Tensor:
        values = torch.rand(batch, 1, h, w, generator=generator) * size["max_disp"]
        return values * (torch.rand(batch, 1, h, w, generator=generator) < 0.15)

    return {"left": torch.rand(batch, 3, h, w, generator=generator),
            "right": torch.rand(batch, 3, h, w, generator=generator),
            "proxy": proxy(), "proxy_right": proxy()}


def mcn_step(size: dict, channels_last: bool, compiled: bool = False,
             batch_size: int = 2) -> Callable[[], None]:
    """The MCN's training step on a batch of ``batch_size`` crops; ``compiled``: its forward
    and losses through ``torch.compile`` (compiled here, its seconds printed)."""
    import torch

    from revlight.completion.module import MCNModule
    from revlight.optim import build_optimizer

    torch.manual_seed(0)
    module = MCNModule({"name": "monoresmatch", "width": size["width"]},
                       channels_last=channels_last)
    module.layout()
    batch = frames(size, batch_size, torch.Generator().manual_seed(0), "mcn_crop")
    optimizer = build_optimizer(module.parameters(), None, 1e-4)
    losses = torch.compile(module.losses) if compiled else module.losses

    def step() -> None:
        optimizer.zero_grad()
        losses(batch)["loss"].backward()
        optimizer.step()

    if compiled:
        start = time.perf_counter()
        step()
        print(f"[torch.compile of the MCN step: {time.perf_counter() - start:.0f} s]",
              flush=True)
    return step


#: The backbones ``backbones.py`` and ``device.py`` time.
BACKBONES = ("stereodepth", "iresnet", "gwcnet", "psmnet", "raftstereo")


def measure_backbone(name: str, mode: str, device: str, size: tuple[int, int], batch: int,
                     max_disp: int, repeats: int) -> dict:
    """One backbone, one mode, in this process: seconds per run and peak memory growth.

    Args:
        name: the registered backbone.
        mode: ``eval`` (forward, ``torch.no_grad``) or ``train`` (forward, loss, backward and
            an Adam step).
        device: where it runs.
        size: the inputs' height and width.
        batch: the inputs' batch size.
        max_disp: the network's largest disparity.
        repeats: timed runs after the warm-up.

    Returns:
        ``params`` (the network's parameters), ``seconds`` (a run) and ``memory_mb`` (the
        peak's growth, see :class:`PeakMemory`).
    """
    import torch
    import torch.nn.functional as F

    import revlight

    torch.manual_seed(0)
    net = revlight.build("backbone", name, max_disp=max_disp).to(device)
    params = sum(p.numel() for p in net.parameters())
    height, width = size
    left = torch.rand(batch, 3, height, width, device=device)
    right = torch.rand(batch, 3, height, width, device=device)
    proxy = torch.rand(batch, 1, height, width, device=device) * (max_disp - 1)
    proxy[torch.rand_like(proxy) < 0.2] = 0  # some invalid pixels, as in real proxies
    valid = proxy > 0
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-4, betas=(0.9, 0.999))
    cuda = torch.device(device).type == "cuda"

    def run() -> None:
        if mode == "eval":
            net.eval()
            with torch.no_grad():
                net(left, right)
        else:
            net.train()
            optimizer.zero_grad(set_to_none=True)
            outputs = net(left, right)
            losses = [w * F.smooth_l1_loss(out[valid], proxy[valid])
                      for w, out in zip(net.loss_weights, outputs)]
            torch.stack(losses).mean().backward()
            optimizer.step()
        if cuda:
            torch.cuda.synchronize()

    memory = PeakMemory(device)
    seconds, _ = time_calls(run, repeats)  # warm-up: allocator, oneDNN primitives, Adam's state
    return {"params": params, "seconds": seconds, "memory_mb": memory.growth_mb()}


def disk_consensus(net, consensus, image, proxy, folder: Path) -> tuple[Any, int]:
    """N single inferences written as PNGs, then read back for the mean and variance
    (``consensus.py``'s ``disk`` row, ``device.py``)."""
    import cv2
    import numpy as np
    import torch

    from revlight.consensus import colour_jitter, pad_to_multiple, sample_points

    padded, proxy_p, (h, w) = pad_to_multiple(image, proxy, consensus.multiple)
    paths = []
    with torch.no_grad():
        for i in range(consensus.n):
            points = sample_points(proxy_p, consensus.p)
            img = colour_jitter(padded, consensus.colour_p)
            flip = bool(torch.rand(()) < consensus.flip_p)
            if flip:
                img, points = img.flip(-1), points.flip(-1)
            out = net(img, points)[-1]
            out = out.flip(-1) if flip else out
            disp = out[0, 0, :h, :w].cpu().numpy()
            path = folder / f"{i:03d}.png"
            cv2.imwrite(str(path), np.round(np.clip(disp, 0, 255.99) * 256).astype(np.uint16))
            paths.append(path)
    stack = np.stack([cv2.imread(str(p), cv2.IMREAD_UNCHANGED).astype(np.float32) / 256 for p in paths])
    mean, var = stack.mean(0), stack.var(0)
    result = np.where(var < consensus.gamma, mean, 0)
    for p in paths:
        p.unlink()
    return torch.from_numpy(result), len(paths)


#: WILD with revlight's own variant of each option that the program's defaults replace.
WILD_OWN = {"name": "wild", "apkr_mode": "own", "ties": "all", "med_border": "valid",
            "dsm_index": "exact", "lrc_valid": True}
METHODS: dict[str, tuple[dict, dict | None]] = {
    "bm": ({"name": "bm"}, None),
    "bm+wild": ({"name": "bm"}, {"name": "wild"}),
    "bm+wild-torch": ({"name": "bm", "native": False}, {"name": "wild", "native": False}),
    "bm+wild-own": ({"name": "bm", "edges": "valid", "grey": "luma"}, WILD_OWN),
    "sgm": ({"name": "sgm"}, None),
    "sgm-torch": ({"name": "sgm", "native": False}, None),
    "sgm+lrc": ({"name": "sgm"}, {"name": "lrc"}),
    "opencv_sgbm": ({"name": "opencv_sgbm"}, None),
    "opencv_sgbm+lrc": ({"name": "opencv_sgbm"}, {"name": "lrc"}),
    "opencv_sgbm_hh": ({"name": "opencv_sgbm", "mode": "hh"}, None),
    "opencv_sgbm_3way": ({"name": "opencv_sgbm", "mode": "sgbm_3way"}, None),
}
