"""Census transform, Hamming distances and census cost volumes (shared by BM and SGM).

The census code of a pixel has one bit per neighbour of its ``window x window`` window
(24 bits for 5 x 5). Neighbours are taken in raster order (top-left first, row by row,
skipping the centre); neighbour ``k`` of ``n = window**2 - 1`` sets bit ``n - 1 - k``, so
the code written in binary lists the neighbours in raster order, most significant first.
A bit is set when the neighbour is strictly darker than the centre (``inclusive=True``: not
brighter, ties setting it, as the BMVC 2017 program that BM reproduces). Image borders are
replicated (``zero_border=True``: the border pixels get code 0, as in that program). Codes are
non-negative ``int32`` (at most 31 bits, so windows 3 and 5).

Cost volumes are float32 (costs are small integers, exact in float32, and +inf marks the
impossible candidates). They are built one candidate disparity at a time: each step is
vectorised over batch x rows x columns and works in a few reused B x H x W buffers that
stay in cache. On the 2-core CPU that measured 2-3 times faster than steps of several
candidates at once, whose temporaries no longer fit in cache.

Costs of a ``block x block`` box (``block > 1``) sum the Hamming distances of the box cells
that exist: inside the image and with a possible candidate (right column ``x - d >= 0``),
rescaled by ``block**2 / (number of such cells)``. Interior costs are therefore plain integer
sums, boxes cut by a border get the mean of their valid part times the box area, and every
candidate with ``x - d >= 0`` (d = 0 included) stays finite: the impossible set is exactly
the contract's ``x - d < 0``.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

from revlight import native as native_kernels

#: ITU-R BT.601 luma weights of R, G, B.
LUMA_601 = (0.299, 0.587, 0.114)

#: OpenCV's fixed-point weights of R, G, B for 8-bit ``cvtColor(..., COLOR_BGR2GRAY)``: the
#: grey level is ``(R * 9798 + G * 19235 + B * 3735 + 2**14) >> 15`` (OpenCV 4 and 5).
OPENCV_GREY = (9798, 19235, 3735)
_OPENCV_GREY_SHIFT = 15

#: Census windows whose codes fit a non-negative int32.
CENSUS_WINDOWS = (3, 5)


def to_grey(image: Tensor) -> Tensor:
    """Grey levels of an image.

    Args:
        image: B x C x H x W float, C = 3 (RGB, ITU-R 601 luma) or 1 (returned as is).

    Returns:
        B x 1 x H x W of the image's dtype.
    """
    if image.dim() != 4 or image.shape[1] not in (1, 3):
        raise ValueError(f"to_grey needs B x 3 x H x W or B x 1 x H x W, got {tuple(image.shape)}")
    if image.shape[1] == 1:
        return image
    r, g, b = LUMA_601
    return r * image[:, 0:1] + g * image[:, 1:2] + b * image[:, 2:3]


def opencv_grey(image: Tensor) -> Tensor:
    """The 8-bit grey levels OpenCV's ``cvtColor(COLOR_BGR2GRAY)`` gives for an image.

    The image is first quantised to 8 bits (``round(255 * x)``, as the PNG it came from), then
    weighted in OpenCV's fixed point with its rounding, so the levels are the integers the
    BMVC 2017 program matches on.

    Args:
        image: B x C x H x W float in [0, 1], C = 3 (RGB) or 1 (quantised only).

    Returns:
        B x 1 x H x W float32 holding integers 0..255.
    """
    if image.dim() != 4 or image.shape[1] not in (1, 3):
        raise ValueError(
            f"opencv_grey needs B x 3 x H x W or B x 1 x H x W, got {tuple(image.shape)}"
        )
    levels = torch.round(image.to(torch.float32) * 255.0).clamp_(0, 255).to(torch.int32)
    if levels.shape[1] == 1:
        return levels.to(torch.float32)
    r, g, b = OPENCV_GREY
    grey = levels[:, 0:1] * r + levels[:, 1:2] * g + levels[:, 2:3] * b
    grey += 1 << (_OPENCV_GREY_SHIFT - 1)
    return torch.bitwise_right_shift(grey, _OPENCV_GREY_SHIFT).to(torch.float32)


def check_census_window(window: int) -> int:
    """The window if it is a supported census window (3 or 5), else ValueError."""
    if isinstance(window, bool) or window not in CENSUS_WINDOWS:
        raise ValueError(
            f"census_window must be one of {CENSUS_WINDOWS} (codes are int32), got {window!r}"
        )
    return window


def census_bits(window: int) -> int:
    """Number of bits of a census code (one per neighbour): 8 for 3 x 3, 24 for 5 x 5."""
    return check_census_window(window) ** 2 - 1


def census_transform(
    grey: Tensor, window: int = 5, inclusive: bool = False, zero_border: bool = False,
    native: bool | str = False,
) -> Tensor:
    """Census codes of a grey image (bit order in the module docstring).

    Args:
        grey: B x 1 x H x W float.
        window: census window side, 3 or 5.
        inclusive: set a bit when the neighbour is not brighter than the centre (centre >=
            neighbour: ties set it), as the BMVC 2017 program does; by default only a
            strictly darker neighbour sets it.
        zero_border: code 0 for the pixels within ``window // 2`` of the image border, which
            the program leaves unset (its buffers start zeroed); by default the border is
            replicated and every pixel gets a code.
        native: whether a CPU image is transformed by :mod:`revlight.native`'s C kernel
            (the same codes): "auto", true or false (the default here; BM passes its own).

    Returns:
        B x 1 x H x W int32 codes.
    """
    if grey.dim() != 4 or grey.shape[1] != 1:
        raise ValueError(f"census_transform needs a grey image B x 1 x H x W, got {tuple(grey.shape)}")
    if not grey.is_floating_point():
        grey = grey.float()
    bits = census_bits(window)
    if grey.dtype == torch.float32 and native_kernels.use(native, grey):
        return native_kernels.census(grey, window, inclusive, zero_border)
    r = window // 2
    height, width = grey.shape[-2:]
    padded = F.pad(grey, (r, r, r, r), mode="replicate")
    code = torch.zeros(grey.shape, dtype=torch.int32, device=grey.device)
    bit = bits - 1
    for dy in range(window):
        for dx in range(window):
            if dy == r and dx == r:
                continue
            neighbour = padded[..., dy:dy + height, dx:dx + width]
            darker = neighbour <= grey if inclusive else neighbour < grey
            code |= darker.to(torch.int32) << bit
            bit -= 1
    if zero_border:
        code[..., :r, :] = 0
        code[..., max(height - r, 0):, :] = 0
        code[..., :, :r] = 0
        code[..., :, max(width - r, 0):] = 0
    return code


def popcount_(x: Tensor, scratch: Tensor | None = None) -> Tensor:
    """Set bits of every int32 element, in place (SWAR: parallel bit counts in the word).

    Args:
        x: int32 tensor, overwritten with its bit counts (0..32). Census codes (at most 31
            bits) never overflow; a set sign bit relies on int32 wrap-around.
        scratch: optional contiguous int32 tensor of ``x``'s shape, reused as temporary.

    Returns:
        ``x``.
    """
    t = torch.empty_like(x) if scratch is None else scratch
    # Bit pairs, nibbles, bytes; the masks also clear what an arithmetic shift drags in.
    torch.bitwise_right_shift(x, 1, out=t)
    t &= 0x55555555
    x -= t
    torch.bitwise_right_shift(x, 2, out=t)
    t &= 0x33333333
    x &= 0x33333333
    x += t
    torch.bitwise_right_shift(x, 4, out=t)
    x += t
    x &= 0x0F0F0F0F
    # Sum the four byte counts without a multiply (no int32 overflow).
    torch.bitwise_right_shift(x, 8, out=t)
    x += t
    torch.bitwise_right_shift(x, 16, out=t)
    x += t
    x &= 0x3F
    return x


def hamming(a: Tensor, b: Tensor) -> Tensor:
    """Hamming distance (popcount of XOR) of int32 codes, broadcast.

    Args:
        a, b: int32 tensors (census codes).

    Returns:
        int32 tensor of bit differences.
    """
    if a.dtype != torch.int32 or b.dtype != torch.int32:
        raise TypeError(f"hamming needs int32 codes, got {a.dtype} and {b.dtype}")
    return popcount_(torch.bitwise_xor(a, b))


def check_block(block: int) -> int:
    """The block if it is a positive odd integer, else ValueError."""
    if isinstance(block, bool) or not isinstance(block, int) or block < 1 or block % 2 == 0:
        raise ValueError(f"block must be a positive odd integer, got {block!r}")
    return block


def _edge_scale(n: int, r: int, block: int, device: torch.device) -> Tensor:
    """block / (cells of a block-wide window centred on each of n positions inside 0..n-1)."""
    i = torch.arange(n, device=device)
    inside = i.clamp(max=r) + (n - 1 - i).clamp(max=r) + 1
    return block / inside.to(torch.float32)


#: How cost boxes meet the image border and the columns x - d < 0 (see CensusCosts).
EDGES = ("valid", "authors")


def check_edges(edges: str) -> str:
    """The edges mode if it is one of :data:`EDGES`, else ValueError."""
    if edges not in EDGES:
        raise ValueError(f"edges must be one of {', '.join(EDGES)}, got {edges!r}")
    return edges


class CensusCosts:
    """The census costs of a pair, one candidate disparity at a time, in reused buffers.

    Each :meth:`plane` call is vectorised over batch x rows x columns; the buffers (a few
    B x H x W images) are allocated once, so a loop over candidates allocates nothing.

    Two ways to treat the edges:

    - ``"valid"``: candidates with ``x - d < 0`` are impossible (+inf), and a box cut by the
      image border or by those columns sums its valid cells, rescaled to the full box (the
      module docstring).
    - ``"authors"``: as the BMVC 2017 program: a right column ``x - d`` outside the image is
      replaced by column 0, so every candidate is finite, and a box cut by the image border
      sums its in-image cells without rescaling (zero outside).

    Args:
        left_census: B x 1 x H x W int32 codes of the left view.
        right_census: B x 1 x H x W int32 codes of the right view.
        block: odd side of the box the Hamming distances are summed over (1: per pixel).
        edges: ``"valid"`` or ``"authors"`` (above).
        scale: factor applied to every cost (float32 multiply; the program's 1 / 600 puts
            5 x 5 boxes of 24-bit distances into [0, 1]).
    """

    def __init__(
        self, left_census: Tensor, right_census: Tensor, block: int = 1, edges: str = "valid",
        scale: float = 1.0,
    ) -> None:
        if left_census.shape != right_census.shape or left_census.dim() != 4 or (
            left_census.shape[1] != 1
        ):
            raise ValueError(
                f"census codes must be two B x 1 x H x W tensors of one shape, got "
                f"{tuple(left_census.shape)} and {tuple(right_census.shape)}"
            )
        for codes in (left_census, right_census):
            if codes.dtype != torch.int32:
                raise TypeError(f"census codes must be int32, got {codes.dtype}")
        self.block = check_block(block)
        self.edges = check_edges(edges)
        self.scale = float(scale)
        self.left = left_census
        batch, _, height, width = left_census.shape
        self.shape = (batch, 1, height, width)
        r = self.r = block // 2
        device = left_census.device
        # Right codes shifted by d (-W < d < W) are the view [W - d, 2W - d) of one padded
        # copy: zeros left of it ("valid" masks those columns anyway), or, for "authors",
        # column 0 on both sides.
        if self.edges == "authors":
            first = right_census[..., :1].expand(batch, 1, height, width)
            self._right = torch.cat([first, right_census, first], dim=3)
        else:
            self._right = F.pad(right_census, (width, 0))
        # Hamming distances live inside a zero border, so box sums need no padding step.
        self._padded = torch.zeros(
            batch, 1, height + 2 * r, width + 2 * r, dtype=torch.int32, device=device
        )
        self._diff = self._padded[..., r:r + height, r:r + width]
        self._scratch = torch.empty(self.shape, dtype=torch.int32, device=device)
        self._plane = torch.empty(self.shape, dtype=torch.float32, device=device)
        if block > 1:
            self._rows = torch.empty(
                batch, 1, height + 2 * r, width, dtype=torch.int32, device=device
            )
            self._box = torch.empty(self.shape, dtype=torch.int32, device=device)
            self._row_scale = _edge_scale(height, r, block, device).view(-1, 1)
            # Columns within r of the left end (x - d < r) of a slice wider than 2r.
            self._col_scale = block / (torch.arange(r, device=device) + r + 1.0)

    def plane(self, d: int, out: Tensor | None = None) -> Tensor:
        """The costs of candidate d: left x against right x - d.

        Args:
            d: candidate disparity, >= 0 (negative shifts too with ``edges="authors"``,
                which self-matching uses).
            out: B x 1 x H x W float32 to write into (a view of a volume); default an
                internal buffer that the next call overwrites.

        Returns:
            B x 1 x H x W float32; +inf where ``x - d < 0`` with ``edges="valid"``.
        """
        out = self._plane if out is None else out
        batch, _, height, width = self.shape
        authors = self.edges == "authors"
        if not authors and d < 0:
            raise ValueError(f"negative shifts need edges='authors', got d={d}")
        if not authors and d >= width:
            return out.fill_(torch.inf)
        if authors:
            out.copy_(self.sums(d))
        elif self.block == 1:
            out.copy_(self._distances(d))
        else:
            self._distances(d)
            self._diff[..., :d] = 0  # impossible cells take no part in any box
            out.copy_(self._box_sums())
            self._rescale(d, out)
        # copy_ then mul_: a multiply straight from int32 into float32 is several times
        # slower; the result is the same float32 product.
        if self.scale != 1.0:
            out.mul_(self.scale)
        if not authors:
            out[..., :d] = torch.inf
        return out

    def _distances(self, d: int) -> Tensor:
        """Per-pixel Hamming distances of candidate d into the zero-bordered buffer."""
        batch, _, height, width = self.shape
        if abs(d) >= width:  # every right column is outside: column 0 throughout
            right = self._right[..., :1].expand(batch, 1, height, width)
        else:
            right = self._right[..., width - d:2 * width - d]
        torch.bitwise_xor(self.left, right, out=self._diff)
        return popcount_(self._diff, self._scratch)

    def sums(self, d: int) -> Tensor:
        """``edges="authors"``: the unscaled box sums of candidate (or shift) d, int32
        B x 1 x H x W, in a buffer the next call overwrites."""
        if self.edges != "authors":
            raise ValueError("sums() is the 'authors' edges' integer costs; use plane()")
        diff = self._distances(d)
        return diff if self.block == 1 else self._box_sums()

    def column_sums(self, d: int, c0: int, c1: int) -> Tensor:
        """``edges="authors"``: :meth:`sums` of shift d for the columns c0..c1-1 only.

        Returns:
            int32 B x 1 x H x (c1 - c0), a new tensor.
        """
        if self.edges != "authors":
            raise ValueError("column_sums() needs edges='authors'")
        r = self.r
        width = self.shape[-1]
        a, b = max(0, c0 - r), min(width, c1 + r)
        source = torch.arange(a, b, device=self.left.device) - d
        source = torch.where((source < 0) | (source >= width), 0, source)
        right = self._right[..., width:2 * width].index_select(3, source)
        diff = popcount_(torch.bitwise_xor(self.left[..., a:b], right))
        if self.block == 1:
            return diff
        # Zero outside the image; cells inside the image but beyond c0 - r .. c1 + r never
        # reach the columns asked for.
        return box_sums(F.pad(diff, (r - (c0 - a), r - (b - c1), r, r)), self.block)

    def _box_sums(self) -> Tensor:
        """The box sums of the distances (zero outside the image), int32 B x 1 x H x W."""
        return box_sums(self._padded, self.block, self._rows, self._box)

    def _rescale(self, d: int, out: Tensor) -> None:
        """Box sums of the valid cells (x >= d, inside the image) rescaled to the full box."""
        block, r = self.block, self.r
        height, width = self.shape[-2:]
        # Boxes cut by a border: count = rows inside x columns inside, both separable.
        if height > 2 * r:
            out[..., :r, :] *= self._row_scale[:r]
            out[..., height - r:, :] *= self._row_scale[height - r:]
        else:
            out *= self._row_scale
        valid = out[..., d:]
        if width - d > 2 * r:
            valid[..., :r] *= self._col_scale
            valid[..., width - d - r:] *= self._col_scale.flip(0)
        else:
            valid *= _edge_scale(width - d, r, block, out.device)


def box_sums(
    padded: Tensor, block: int, rows: Tensor | None = None, out: Tensor | None = None
) -> Tensor:
    """Sums over the ``block x block`` boxes of an image with a zero border of ``block // 2``.

    Separable: sums along rows, then along columns, by adding shifted views.

    Args:
        padded: B x C x (H + block - 1) x (W + block - 1), block >= 3 (odd).
        block: odd box side.
        rows, out: optional buffers B x C x (H + block - 1) x W and B x C x H x W.

    Returns:
        B x C x H x W, the dtype of ``padded`` (``out`` when given).
    """
    height, width = padded.shape[-2] - block + 1, padded.shape[-1] - block + 1
    rows = torch.add(padded[..., 0:width], padded[..., 1:width + 1], out=rows)
    for k in range(2, block):
        rows += padded[..., k:k + width]
    out = torch.add(rows[..., 0:height, :], rows[..., 1:height + 1, :], out=out)
    for k in range(2, block):
        out += rows[..., k:k + height, :]
    return out


def census_cost_volume(
    left_census: Tensor, right_census: Tensor, max_disp: int, block: int = 1,
    edges: str = "valid", scale: float = 1.0,
) -> Tensor:
    """Census Hamming cost volume, optionally summed over a box (see the module docstring).

    Built one candidate at a time into the preallocated volume; no other temporary is larger
    than a few B x H x W images.

    Args:
        left_census: B x 1 x H x W int32 codes of the left view.
        right_census: B x 1 x H x W int32 codes of the right view.
        max_disp: the largest candidate D.
        block: odd side of the aggregation box (1: per-pixel Hamming distance).
        edges: ``"valid"`` or ``"authors"``, as :class:`CensusCosts`.
        scale: factor applied to every cost.

    Returns:
        B x (D+1) x H x W float32, contiguous (lower = better). ``"valid"``: +inf where
        ``x - d < 0``, d = 0 finite everywhere, integer valued away from borders (exact in
        float32) when ``scale`` is 1. ``"authors"``: finite everywhere.
    """
    costs = CensusCosts(left_census, right_census, block, edges, scale)
    batch, _, height, width = costs.shape
    cost = torch.empty(
        (batch, max_disp + 1, height, width), dtype=torch.float32, device=left_census.device
    )
    last = max_disp if costs.edges == "authors" else min(max_disp, width - 1)
    for d in range(last + 1):
        costs.plane(d, out=cost[:, d:d + 1])
    cost[:, last + 1:] = torch.inf  # "valid": candidates that no column can take
    return cost
