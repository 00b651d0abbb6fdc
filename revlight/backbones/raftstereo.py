"""RAFT-Stereo (Lipson, Teed, Deng, 3DV 2021), written for revlight from the official
princeton-vl/RAFT-Stereo (6068c1a), with its parameter names, so its released files load.

feature extraction -> cost volume -> aggregation -> disparity head, the RAFT way:

- features (``fnet``): a residual encoder with instance norm on both images, 256 channels at
  1/2**n_downsample (1/4 by default); with ``shared_backbone`` the context encoder's trunk
  gives them instead, through ``conv2``;
- context (``cnet``): the same trunk with batch norm on the left image, two heads per GRU
  level (1/4, 1/8, 1/16 by default): the hidden states (tanh) and the context (ReLU), which
  ``context_zqr_convs`` turn into the z, r and q terms each GRU adds inside its gates;
- cost volume: the dot products of the two feature maps along each row, divided by the
  square root of the channels, in float32, and a pyramid of ``corr_levels`` levels pooled 2x
  along the right image's width;
- aggregation: ``iters`` updates of the multi-level convolutional GRUs (coarse to fine,
  each level reading the one above just updated), each looking up the pyramid at
  ``corr_radius`` offsets around the current match and predicting a change of it (its
  vertical part zeroed: the match stays on the epipolar line);
- head: the finest GRU's convex upsampling mask (9 weights per output pixel, softmax) turns
  the 1/4 match into a full-resolution disparity.

The network's x-flow is the right image's x minus the left's, the negative disparity; this
module returns the disparity (positive), as every revlight backbone does. Training returns
the map of every update (``train_iters``, first to last: coarse to fine in the contract's
sense, each refining the one before), eval the last of ``iters``. Images are B x 3 x H x W in
[0, 1] (the official code takes [0, 255] and maps both to [-1, 1]), H and W multiples of 32
(the official evaluation pads to 32). BatchNorm is frozen in training (running statistics
used and kept, affine parameters learnt), as the official ``train_stereo.py`` does.

``max_disp`` is accepted for a uniform interface (the loss's ``max_disp_mask``, the pictures'
scale) and does not limit the output. The official sequence loss (:class:`revlight.losses.
SequenceLoss`, gamma 0.9) weighs the updates: ``loss_weights`` holds its weights, the last 1.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from revlight.backbones.common import check_stereo_pair

MULTIPLE = 32


def sequence_weights(count: int, gamma: float = 0.9) -> list[float]:
    """The official sequence loss's weights of ``count`` updates, first to last: gamma
    adjusted so that the first of 16 updates weighs gamma**15 whatever the count
    (``gamma ** (15 / (count - 1))`` per step), the last 1."""
    if count < 2:
        return [1.0] * count
    adjusted = gamma ** (15 / (count - 1))
    return [adjusted ** (count - i - 1) for i in range(count)]


def _norm(kind: str, channels: int) -> nn.Module:
    if kind == "batch":
        return nn.BatchNorm2d(channels)
    if kind == "instance":
        return nn.InstanceNorm2d(channels)  # no affine parameters: nothing in the state dict
    if kind == "group":
        return nn.GroupNorm(channels // 8, channels)
    if kind == "none":
        return nn.Sequential()
    raise ValueError(f"raftstereo: norm must be batch, instance, group or none, got {kind!r}")


class ResidualBlock(nn.Module):
    """Two 3 x 3 convolutions, each normalised and rectified before the skip is added, and a
    ReLU after the sum; a 1 x 1 convolution (and the third norm, the same module, so the state
    dict names it twice) on the skip where the stride or the width changes."""

    def __init__(self, in_planes: int, planes: int, norm: str, stride: int = 1) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(in_planes, planes, 3, stride=stride, padding=1)
        self.conv2 = nn.Conv2d(planes, planes, 3, padding=1)
        self.relu = nn.ReLU(inplace=True)
        self.norm1, self.norm2 = _norm(norm, planes), _norm(norm, planes)
        self.downsample: nn.Module | None = None
        if stride != 1 or in_planes != planes:
            self.norm3 = _norm(norm, planes)
            self.downsample = nn.Sequential(nn.Conv2d(in_planes, planes, 1, stride=stride),
                                            self.norm3)

    def forward(self, x: Tensor) -> Tensor:
        y = self.relu(self.norm1(self.conv1(x)))
        y = self.relu(self.norm2(self.conv2(y)))
        if self.downsample is not None:
            x = self.downsample(x)
        return self.relu(x + y)


def _layer(in_planes: int, planes: int, norm: str, stride: int) -> nn.Sequential:
    return nn.Sequential(ResidualBlock(in_planes, planes, norm, stride),
                         ResidualBlock(planes, planes, norm, 1))


def _init_encoder(module: nn.Module) -> None:
    """The official encoders' initialisation: He normal (fan out) convolution weights, norm
    weights 1 and biases 0; convolution biases keep PyTorch's default."""
    for m in module.modules():
        if isinstance(m, nn.Conv2d):
            nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
        elif isinstance(m, (nn.BatchNorm2d, nn.InstanceNorm2d, nn.GroupNorm)):
            if m.weight is not None:
                nn.init.constant_(m.weight, 1)
                nn.init.constant_(m.bias, 0)


class _Trunk(nn.Module):
    """The encoders' shared start: a 7 x 7 convolution and three residual layers (64, 96,
    128 channels), striding to 1/2**downsample."""

    def __init__(self, norm: str, downsample: int) -> None:
        super().__init__()
        self.norm1 = _norm(norm, 64)
        self.conv1 = nn.Conv2d(3, 64, 7, stride=1 + (downsample > 2), padding=3)
        self.relu1 = nn.ReLU(inplace=True)
        self.layer1 = _layer(64, 64, norm, 1)
        self.layer2 = _layer(64, 96, norm, 1 + (downsample > 1))
        self.layer3 = _layer(96, 128, norm, 1 + (downsample > 0))

    def trunk(self, x: Tensor) -> Tensor:
        x = self.relu1(self.norm1(self.conv1(x)))
        return self.layer3(self.layer2(self.layer1(x)))


class FeatureEncoder(_Trunk):
    """``fnet``: the trunk with instance norm and a 1 x 1 projection to ``output_dim``; both
    images in one batch."""

    def __init__(self, output_dim: int = 256, downsample: int = 2) -> None:
        super().__init__("instance", downsample)
        self.conv2 = nn.Conv2d(128, output_dim, 1)
        _init_encoder(self)

    def forward(self, images: Sequence[Tensor]) -> tuple[Tensor, ...]:
        x = self.conv2(self.trunk(torch.cat(list(images), dim=0)))
        return x.split(images[0].shape[0], dim=0)


class ContextEncoder(_Trunk):
    """``cnet``: the trunk, two more residual layers (1/2 and 1/4 of the trunk's size), and
    per level a hidden-state head and a context head (``outputs08``, ``outputs16``,
    ``outputs32``: the names of the official code, literal at ``n_downsample=3``)."""

    def __init__(self, dims: Sequence[Sequence[int]], norm: str, downsample: int) -> None:
        super().__init__(norm, downsample)
        self.layer4 = _layer(128, 128, norm, 2)
        self.layer5 = _layer(128, 128, norm, 2)

        def head(channels: int) -> nn.Sequential:
            return nn.Sequential(ResidualBlock(128, 128, norm, 1),
                                 nn.Conv2d(128, channels, 3, padding=1))

        self.outputs08 = nn.ModuleList([head(d[2]) for d in dims])
        self.outputs16 = nn.ModuleList([head(d[1]) for d in dims])
        self.outputs32 = nn.ModuleList([nn.Conv2d(128, d[0], 3, padding=1) for d in dims])
        _init_encoder(self)

    def forward(self, x: Tensor, levels: int, both: bool = False
                ) -> tuple[list[list[Tensor]], Tensor | None]:
        """The heads of the first ``levels`` levels (finest first), each [hidden, context],
        of the left images; with ``both`` (a batch of left then right images) also the
        trunk's output of the whole batch (the shared backbone's features)."""
        x = self.trunk(x)
        whole = x if both else None
        if both:
            x = x[: x.shape[0] // 2]
        outputs = [[h(x) for h in self.outputs08]]
        if levels > 1:
            y = self.layer4(x)
            outputs.append([h(y) for h in self.outputs16])
        if levels > 2:
            z = self.layer5(y)
            outputs.append([h(z) for h in self.outputs32])
        return outputs, whole


class ConvGRU(nn.Module):
    """A convolutional GRU whose gates also add context terms: z = sigmoid(Wz [h, x] + cz),
    r = sigmoid(Wr [h, x] + cr), q = tanh(Wq [r h, x] + cq), h' = (1 - z) h + z q."""

    def __init__(self, hidden: int, inputs: int) -> None:
        super().__init__()
        self.convz = nn.Conv2d(hidden + inputs, hidden, 3, padding=1)
        self.convr = nn.Conv2d(hidden + inputs, hidden, 3, padding=1)
        self.convq = nn.Conv2d(hidden + inputs, hidden, 3, padding=1)

    def forward(self, h: Tensor, cz: Tensor, cr: Tensor, cq: Tensor, *inputs: Tensor) -> Tensor:
        x = torch.cat(inputs, dim=1)
        hx = torch.cat([h, x], dim=1)
        z = torch.sigmoid(self.convz(hx) + cz)
        r = torch.sigmoid(self.convr(hx) + cr)
        q = torch.tanh(self.convq(torch.cat([r * h, x], dim=1)) + cq)
        return (1 - z) * h + z * q


class MotionEncoder(nn.Module):
    """The lookup's correlations and the current flow, encoded: 126 features, then the flow's
    two channels (128 in all)."""

    def __init__(self, corr_planes: int) -> None:
        super().__init__()
        self.convc1 = nn.Conv2d(corr_planes, 64, 1)
        self.convc2 = nn.Conv2d(64, 64, 3, padding=1)
        self.convf1 = nn.Conv2d(2, 64, 7, padding=3)
        self.convf2 = nn.Conv2d(64, 64, 3, padding=1)
        self.conv = nn.Conv2d(128, 126, 3, padding=1)

    def forward(self, flow: Tensor, corr: Tensor) -> Tensor:
        c = F.relu(self.convc2(F.relu(self.convc1(corr))))
        f = F.relu(self.convf2(F.relu(self.convf1(flow))))
        return torch.cat([F.relu(self.conv(torch.cat([c, f], dim=1))), flow], dim=1)


class FlowHead(nn.Module):
    def __init__(self, inputs: int, hidden: int = 256) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(inputs, hidden, 3, padding=1)
        self.conv2 = nn.Conv2d(hidden, 2, 3, padding=1)

    def forward(self, x: Tensor) -> Tensor:
        return self.conv2(F.relu(self.conv1(x)))


def _pool2x(x: Tensor) -> Tensor:
    return F.avg_pool2d(x, 3, stride=2, padding=1)


def _resize_to(x: Tensor, like: Tensor) -> Tensor:
    return F.interpolate(x, size=like.shape[2:], mode="bilinear", align_corners=True)


class UpdateBlock(nn.Module):
    """The multi-level GRUs (``gru08`` finest, ``gru16``, ``gru32``), the flow head and the
    upsampling mask. Levels update coarse to fine, each reading the one above as just
    updated and the one below pooled; the finest also reads the motion features."""

    def __init__(self, hidden: Sequence[int], corr_planes: int, levels: int,
                 factor: int) -> None:
        super().__init__()
        self.levels = levels
        self.encoder = MotionEncoder(corr_planes)
        self.gru08 = ConvGRU(hidden[2], 128 + hidden[1] * (levels > 1))
        self.gru16 = ConvGRU(hidden[1], hidden[0] * (levels == 3) + hidden[2])
        self.gru32 = ConvGRU(hidden[0], hidden[1])
        self.flow_head = FlowHead(hidden[2], 256)
        self.mask = nn.Sequential(nn.Conv2d(hidden[2], 256, 3, padding=1), nn.ReLU(inplace=True),
                                  nn.Conv2d(256, factor * factor * 9, 1))

    def forward(self, net: list[Tensor], inp: list[list[Tensor]], corr: Tensor | None = None,
                flow: Tensor | None = None, iter08: bool = True, iter16: bool = True,
                iter32: bool = True, update: bool = True
                ) -> tuple[list[Tensor], Tensor | None, Tensor | None]:
        if iter32:
            net[2] = self.gru32(net[2], *inp[2], _pool2x(net[1]))
        if iter16:
            if self.levels > 2:
                net[1] = self.gru16(net[1], *inp[1], _pool2x(net[0]), _resize_to(net[2], net[1]))
            else:
                net[1] = self.gru16(net[1], *inp[1], _pool2x(net[0]))
        if iter08:
            motion = self.encoder(flow, corr)
            if self.levels > 1:
                net[0] = self.gru08(net[0], *inp[0], motion, _resize_to(net[1], net[0]))
            else:
                net[0] = self.gru08(net[0], *inp[0], motion)
        if not update:
            return net, None, None
        return net, 0.25 * self.mask(net[0]), self.flow_head(net[0])


class CorrPyramid:
    """The 1-D correlation volume of two feature maps and its pyramid, looked up around a
    match: the official pure-torch ``CorrBlock1D`` (no CUDA sampler needed).

    Level ``i`` averages 2**i neighbouring right positions; a lookup at right position ``x``
    reads level ``i`` at ``x / 2**i + k`` for ``k = -radius .. radius``, linearly
    interpolated, zero outside the row. Channels: level-major, offsets ascending.
    """

    def __init__(self, left: Tensor, right: Tensor, levels: int, radius: int) -> None:
        b, d, h, w = left.shape
        volume = torch.einsum("bdhi,bdhj->bhij", left.float(), right.float()) / d ** 0.5
        volume = volume.reshape(b * h * w, 1, 1, right.shape[-1])
        self.pyramid = [volume]
        for _ in range(levels - 1):
            volume = F.avg_pool2d(volume, (1, 2), stride=(1, 2))
            self.pyramid.append(volume)
        self.radius, self.shape = radius, (b, h, w)

    def __call__(self, coords_x: Tensor) -> Tensor:
        b, h, w = self.shape
        r = self.radius
        offsets = torch.linspace(-r, r, 2 * r + 1, device=coords_x.device, dtype=torch.float32)
        x = coords_x.reshape(b * h * w, 1, 1, 1).float()
        out = []
        for i, volume in enumerate(self.pyramid):
            xs = x / 2 ** i + offsets.view(1, 1, -1, 1)
            width = volume.shape[-1]
            # grid_sample's coordinates (align_corners=True): -1 .. 1 spans the row's pixels
            grid = torch.cat([2 * xs / (width - 1) - 1, torch.zeros_like(xs)], dim=-1)
            sampled = F.grid_sample(volume, grid, mode="bilinear", padding_mode="zeros",
                                    align_corners=True)
            out.append(sampled.view(b, h, w, -1))
        return torch.cat(out, dim=-1).permute(0, 3, 1, 2).contiguous().float()


class RAFTStereo(nn.Module):
    """RAFT-Stereo with the official defaults (train_stereo.py and evaluate_stereo.py at
    6068c1a; see the module docstring).

    Args:
        max_disp: kept for the interface (``max_disp_mask``, pictures); not a limit.
        iters: updates in eval mode (32, the official evaluation).
        train_iters: updates in training mode (22, the README's training).
        hidden_dims: the GRUs' widths, coarsest first (the official order).
        corr_levels, corr_radius: the pyramid's levels and the lookup's radius.
        n_downsample: the GRUs' finest level is 1/2**n_downsample of the input.
        context_norm: the context encoder's norm (batch, instance, group, none).
        n_gru_layers: GRU levels (1 to 3).
        shared_backbone: features from the context encoder's trunk (the realtime model).
        slow_fast_gru: the coarser GRUs update more often than the finest (realtime).
        freeze_bn: BatchNorm in eval mode during training too (the official training).
        loss_weights: one per training update; default the sequence loss's (gamma 0.9).
    """

    multiple = MULTIPLE

    def __init__(self, max_disp: int = 192, iters: int = 32, train_iters: int = 22,
                 hidden_dims: Sequence[int] = (128, 128, 128), corr_levels: int = 4,
                 corr_radius: int = 4, n_downsample: int = 2, context_norm: str = "batch",
                 n_gru_layers: int = 3, shared_backbone: bool = False,
                 slow_fast_gru: bool = False, freeze_bn: bool = True,
                 loss_weights: Sequence[float] | None = None) -> None:
        super().__init__()
        if not 1 <= int(n_gru_layers) <= 3:
            raise ValueError(f"raftstereo: n_gru_layers must be 1, 2 or 3, got {n_gru_layers}")
        if int(iters) < 1 or int(train_iters) < 1:
            raise ValueError(f"raftstereo: iters and train_iters must be at least 1, got "
                             f"{iters} and {train_iters}")
        hidden = [int(h) for h in hidden_dims]
        if len(hidden) != 3:
            raise ValueError(f"raftstereo: hidden_dims takes 3 widths, got {list(hidden_dims)}")
        self.max_disp, self.iters, self.train_iters = int(max_disp), int(iters), int(train_iters)
        self.levels, self.radius = int(corr_levels), int(corr_radius)
        self.n_downsample, self.n_gru_layers = int(n_downsample), int(n_gru_layers)
        self.shared_backbone, self.slow_fast_gru = bool(shared_backbone), bool(slow_fast_gru)
        self.freeze_bn = bool(freeze_bn)
        self.factor = 2 ** self.n_downsample
        self.cnet = ContextEncoder([hidden, hidden], context_norm, self.n_downsample)
        self.update_block = UpdateBlock(hidden, self.levels * (2 * self.radius + 1),
                                        self.n_gru_layers, self.factor)
        self.context_zqr_convs = nn.ModuleList(
            [nn.Conv2d(hidden[i], hidden[i] * 3, 3, padding=1) for i in range(self.n_gru_layers)])
        if self.shared_backbone:
            self.conv2 = nn.Sequential(ResidualBlock(128, 128, "instance", 1),
                                       nn.Conv2d(128, 256, 3, padding=1))
        else:
            self.fnet = FeatureEncoder(256, self.n_downsample)
        self.loss_weights = (tuple(sequence_weights(self.train_iters)) if loss_weights is None
                             else tuple(float(w) for w in loss_weights))
        if len(self.loss_weights) != self.train_iters:
            raise ValueError(f"raftstereo returns {self.train_iters} maps in training; got "
                             f"{len(self.loss_weights)} loss weights")

    def train(self, mode: bool = True) -> RAFTStereo:
        super().train(mode)
        if mode and self.freeze_bn:
            for m in self.modules():
                if isinstance(m, nn.BatchNorm2d):
                    m.eval()
        return self

    def upsample(self, flow: Tensor, mask: Tensor) -> Tensor:
        """Convex upsampling: each full-resolution value a softmax-weighted mean of the 3 x 3
        coarse values around it (times the factor: the flow in full-resolution pixels)."""
        n, c, h, w = flow.shape
        f = self.factor
        mask = torch.softmax(mask.view(n, 1, 9, f, f, h, w), dim=2)
        up = F.unfold(f * flow, (3, 3), padding=1).view(n, c, 9, 1, 1, h, w)
        up = (mask * up).sum(dim=2)  # n x c x f x f x h x w
        return up.permute(0, 1, 4, 2, 5, 3).reshape(n, c, f * h, f * w)

    def forward(self, left: Tensor, right: Tensor, iters: int | None = None,
                flow_init: Tensor | None = None) -> list[Tensor]:
        check_stereo_pair(left, right, MULTIPLE, "raftstereo")
        steps = int(iters or (self.train_iters if self.training else self.iters))
        image1, image2 = 2 * left - 1, 2 * right - 1  # the official 2 (x / 255) - 1 of 0-255
        if self.shared_backbone:
            heads, whole = self.cnet(torch.cat([image1, image2], dim=0), self.n_gru_layers,
                                     both=True)
            fmap1, fmap2 = self.conv2(whole).split(whole.shape[0] // 2, dim=0)
        else:
            heads, _ = self.cnet(image1, self.n_gru_layers)
            fmap1, fmap2 = self.fnet([image1, image2])
        net = [torch.tanh(level[0]) for level in heads]
        inp = [list(conv(torch.relu(level[1])).split(conv.out_channels // 3, dim=1))
               for level, conv in zip(heads, self.context_zqr_convs)]
        with torch.autocast(left.device.type, enabled=False):
            corr_fn = CorrPyramid(fmap1, fmap2, self.levels, self.radius)
        b, _, h, w = net[0].shape
        xs = torch.arange(w, device=left.device, dtype=torch.float32).view(1, 1, 1, w)
        ys = torch.arange(h, device=left.device, dtype=torch.float32).view(1, 1, h, 1)
        coords0 = torch.cat([xs.expand(b, 1, h, w), ys.expand(b, 1, h, w)], dim=1)
        coords1 = coords0.clone() if flow_init is None else coords0 + flow_init
        n = self.n_gru_layers
        outputs = []
        for step in range(steps):
            coords1 = coords1.detach()
            with torch.autocast(left.device.type, enabled=False):
                corr = corr_fn(coords1[:, :1])
            flow = coords1 - coords0
            if n == 3 and self.slow_fast_gru:
                net, _, _ = self.update_block(net, inp, iter32=True, iter16=False,
                                              iter08=False, update=False)
            if n >= 2 and self.slow_fast_gru:
                net, _, _ = self.update_block(net, inp, iter32=n == 3, iter16=True,
                                              iter08=False, update=False)
            net, mask, delta = self.update_block(net, inp, corr, flow, iter32=n == 3,
                                                 iter16=n >= 2)
            delta = torch.cat([delta[:, :1], torch.zeros_like(delta[:, 1:])], dim=1)
            coords1 = coords1 + delta
            if not self.training and step < steps - 1:
                continue  # eval: only the last update is upsampled
            with torch.autocast(left.device.type, enabled=False):
                up = self.upsample((coords1 - coords0).float(), mask.float())[:, :1]
            outputs.append(-up)  # the x-flow is the negative disparity
        return outputs
