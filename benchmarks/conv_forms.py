"""The MCN's least efficient convolutions, each written in other forms: is oneDNN's the
fastest way to train them on this CPU?

The layers (at the README's sizes: B2, 128 x 192 crops, width 0.25) are those where oneDNN's
channels-last convolution reaches the lowest rate in the training step: the 2 x 3 and 4 x 6
maps of 128-256 channels at the bottom of the encoder, the disparity heads and residuals with
1 or 2 output channels at full size, 1 x 1 reductions, and two ordinary 3 x 3 layers of 8
channels at full size for comparison. Each form computes the same convolution (the largest
difference from oneDNN's output is printed; beyond 1e-4 of its largest value the script stops) and is timed forward and backward (the mean of
``--runs`` calls after three warm-ups):

- ``oneDNN``: ``torch.nn.functional.conv2d`` on channels-last input and weights, as the MCN
  trains;
- ``channels-first``: the same on contiguous NCHW tensors;
- ``unfold``: ``torch.nn.functional.unfold`` and one matrix product;
- ``taps``: one matrix product of the padded NHWC input into every tap's outputs, then the
  shifted sum of the taps;
- ``linear`` (1 x 1 only): ``torch.nn.functional.linear`` over the NHWC view.

Prints one row a layer: milliseconds per form, and the fastest.

    python benchmarks/conv_forms.py --threads 2
"""

from __future__ import annotations

import time
from collections.abc import Callable

from _common import apply_smoke, benchmark_parser, markdown_table, set_threads

#: (name, input B x C x H x W, output channels, kernel size).
LAYERS = (
    ("estimation.conv6_1", (2, 256, 2, 3), 256, 3),
    ("estimation.conv6", (2, 128, 4, 6), 256, 3),
    ("estimation.conv5_1", (2, 128, 4, 6), 128, 3),
    ("refinement.r_res0", (2, 10, 128, 192), 1, 3),
    ("refinement.r_res1", (2, 18, 64, 96), 1, 3),
    ("estimation.disp.0", (2, 8, 128, 192), 2, 3),
    ("estimation.disp.1", (2, 8, 64, 96), 2, 3),
    ("stem.up_conv12", (2, 16, 128, 192), 8, 1),
    ("estimation.conv_redir", (2, 32, 32, 48), 16, 1),
    ("refinement.r_iconv0", (2, 18, 128, 192), 8, 3),
)
SMOKE_LAYERS = (("small 3 x 3", (1, 8, 16, 24), 2, 3), ("small 1 x 1", (1, 8, 16, 24), 4, 1))


def forms(weight, bias, k: int) -> dict[str, Callable]:
    """Each form of the convolution with ``weight`` (Cout x C x k x k, stride 1, same size)."""
    import torch.nn.functional as F

    cout, pad = weight.shape[0], k // 2

    def onednn(x):
        return F.conv2d(x, weight, bias, padding=pad)

    def channels_first(x):
        return F.conv2d(x.contiguous(), weight.contiguous(), bias, padding=pad)

    def unfold(x):
        n, _, h, w = x.shape
        columns = F.unfold(x, k, padding=pad)
        return (weight.reshape(cout, -1) @ columns + bias[:, None]).reshape(n, cout, h, w)

    def taps(x):
        n, c, h, w = x.shape
        padded = F.pad(x, (pad,) * 4).permute(0, 2, 3, 1)
        every = F.linear(padded, weight.permute(2, 3, 0, 1).reshape(k * k * cout, c))
        every = every.reshape(n, h + 2 * pad, w + 2 * pad, k * k, cout)
        total = sum(every[:, i:i + h, j:j + w, i * k + j] for i in range(k) for j in range(k))
        return (total + bias).permute(0, 3, 1, 2)

    found = {"oneDNN": onednn, "channels-first": channels_first, "unfold": unfold, "taps": taps}
    if k == 1:
        found["linear"] = lambda x: F.linear(x.permute(0, 2, 3, 1), weight.reshape(cout, -1),
                                             bias).permute(0, 3, 1, 2)
    return found


def measure(shape: tuple, cout: int, k: int, runs: int) -> dict[str, tuple[float, float]]:
    """Form -> (ms forward and backward, largest difference from oneDNN's output)."""
    import torch

    g = torch.Generator().manual_seed(0)
    weight = torch.randn(cout, shape[1], k, k, generator=g).contiguous(
        memory_format=torch.channels_last).requires_grad_()
    bias = torch.randn(cout, generator=g).requires_grad_()
    x = torch.rand(shape, generator=g).contiguous(memory_format=torch.channels_last)
    x.requires_grad_()
    found = forms(weight, bias, k)
    with torch.no_grad():
        reference = found["oneDNN"](x)
    out = {}
    for name, fn in found.items():
        with torch.no_grad():
            difference = (fn(x) - reference).abs().max().item()
        if difference > 1e-4 * max(1.0, reference.abs().max().item()):
            raise ValueError(f"the {name} form of a {tuple(shape)} -> {cout} convolution "
                             f"differs from oneDNN's by {difference:.3g}")

        def step() -> None:
            y = fn(x)
            y.backward(torch.ones_like(y))

        for _ in range(3):
            step()
        start = time.perf_counter()
        for _ in range(runs):
            step()
        out[name] = ((time.perf_counter() - start) / runs * 1000, difference)
    return out


def main(argv: list[str] | None = None) -> None:
    parser = benchmark_parser(__doc__, "two small layers, one timed call")
    parser.add_argument("--threads", type=int, default=2, help="torch's intra-op threads")
    parser.add_argument("--runs", type=int, default=20, help="timed calls of each form")
    args = parser.parse_args(argv)
    smoke = apply_smoke(args, runs=1)
    set_threads(args.threads)
    names = ("oneDNN", "channels-first", "unfold", "taps", "linear")
    rows = []
    for layer, shape, cout, k in SMOKE_LAYERS if smoke else LAYERS:
        found = measure(shape, cout, k, args.runs)
        fastest = min(found, key=lambda name: found[name][0])
        worst = max(difference for _, difference in found.values())
        rows.append((layer, f"{' x '.join(map(str, shape))} -> {cout}, {k} x {k}",
                     *(f"{found[name][0]:.2f}" if name in found else "-" for name in names),
                     fastest, f"{worst:.0e}"))
    print(markdown_table(("layer", "input -> output, kernel", *(f"{n} ms" for n in names),
                          "fastest", "largest difference"), rows, "llrrrrrll"))


if __name__ == "__main__":
    main()
