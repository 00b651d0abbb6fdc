"""Stereodepth: monodepth2's ResNet-18 encoder-decoder fed with both views (the paper's
"Stereodepth" baseline, after Watson et al., "Self-supervised monocular depth hints").

feature extraction -> cost volume -> aggregation -> disparity head, for a network without an
explicit cost volume:

- features: a ResNet-18 encoder (written here; not ImageNet-pretrained, as in the authors'
  runs) whose first convolution takes 6 channels, the left and right images stacked, after
  monodepth2's normalisation ``(x - 0.45) / 0.225``; five feature maps at 1/2 .. 1/32;
- cost volume: none; matching is learned by the encoder from the stacked views (early
  fusion);
- aggregation: monodepth2's depth decoder, five upsampling stages (nearest x2, 3 x 3
  reflection-padded convolutions with ELU, skips from the encoder);
- head: ``sigmoid(.) * max_disp`` at scales 1/4, 1/2 and 1, the coarser two upsampled
  bilinearly (align_corners=True) to the input size.

Training returns the three maps (1/4, 1/2, full: coarse to fine), eval the full one.
H and W must be multiples of 32 (the encoder's stride; the decoder concatenates its skips)
and at least 64 (the first decoder convolution pads the 1/32 features by reflection).

Module names follow monodepth2 and torchvision (``encoder.encoder.layer1.0.conv1``,
``decoder.decoder.<i>``), so the authors' checkpoints load as they are. The encoder keeps
ResNet-18's 1000-way ``fc`` layer, which is never called: the released checkpoints hold it and
it is part of the 14.85 M parameters of the original model; it is frozen (``requires_grad``
False), as it receives no gradient, so DDP trains the network without searching for unused
parameters.

Loss weights: not published for Stereodepth; monodepth2 weighs its scales equally (1, 1, 1).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from revlight.backbones.common import check_loss_weights, check_stereo_pair, upsample_disparity

MULTIPLE = 32
#: The 1/32 features must be 2 px at least: the decoder's reflection padding needs them.
MINIMUM = 64
#: monodepth2's input normalisation.
MEAN, STD = 0.45, 0.225
ENCODER_CHANNELS = (64, 64, 128, 256, 512)
DECODER_CHANNELS = (16, 32, 64, 128, 256)
SCALES = (0, 1, 2)


class ResNetBlock(nn.Module):
    """ResNet's basic block: two 3 x 3 conv-BN, the (projected) input added, then ReLU."""

    def __init__(self, inplanes: int, planes: int, stride: int = 1) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(inplanes, planes, 3, stride=stride, padding=1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = nn.Conv2d(planes, planes, 3, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(planes)
        self.downsample = None
        if stride != 1 or inplanes != planes:
            self.downsample = nn.Sequential(
                nn.Conv2d(inplanes, planes, 1, stride=stride, bias=False), nn.BatchNorm2d(planes)
            )

    def forward(self, x: Tensor) -> Tensor:
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        identity = x if self.downsample is None else self.downsample(x)
        return self.relu(out + identity)


class ResNet18(nn.Module):
    """ResNet-18 with ``in_channels`` inputs (torchvision's layout and names)."""

    def __init__(self, in_channels: int = 3) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(in_channels, 64, 7, stride=2, padding=3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, stride=2, padding=1)
        self.layer1 = nn.Sequential(ResNetBlock(64, 64), ResNetBlock(64, 64))
        self.layer2 = nn.Sequential(ResNetBlock(64, 128, 2), ResNetBlock(128, 128))
        self.layer3 = nn.Sequential(ResNetBlock(128, 256, 2), ResNetBlock(256, 256))
        self.layer4 = nn.Sequential(ResNetBlock(256, 512, 2), ResNetBlock(512, 512))
        # Kept for the checkpoints (and the parameter count); the encoder never calls it, so
        # it is frozen: DDP would otherwise wait for its gradients.
        self.fc = nn.Linear(512, 1000).requires_grad_(False)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)


class ResnetEncoder(nn.Module):
    """monodepth2's encoder: normalise, then the five ResNet-18 stages."""

    def __init__(self, in_channels: int = 6) -> None:
        super().__init__()
        self.encoder = ResNet18(in_channels)

    def forward(self, x: Tensor) -> list[Tensor]:
        """B x 6 x H x W in [0, 1] -> features at 1/2 (64), 1/4 (64), 1/8, 1/16, 1/32."""
        net = self.encoder
        stem = net.relu(net.bn1(net.conv1((x - MEAN) / STD)))
        f1 = net.layer1(net.maxpool(stem))
        f2 = net.layer2(f1)
        f3 = net.layer3(f2)
        return [stem, f1, f2, f3, net.layer4(f3)]


class Conv3x3(nn.Module):
    """3 x 3 convolution after reflection padding."""

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__()
        self.pad = nn.ReflectionPad2d(1)
        self.conv = nn.Conv2d(in_channels, out_channels, 3)

    def forward(self, x: Tensor) -> Tensor:
        return self.conv(self.pad(x))


class ConvBlock(nn.Module):
    """:class:`Conv3x3` followed by ELU."""

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__()
        self.conv = Conv3x3(in_channels, out_channels)
        self.nonlin = nn.ELU(inplace=True)

    def forward(self, x: Tensor) -> Tensor:
        return self.nonlin(self.conv(x))


class DepthDecoder(nn.Module):
    """monodepth2's decoder with disparity heads at scales 0, 1, 2 (full, 1/2, 1/4).

    ``decoder`` lists, as monodepth2's ModuleList does, ``upconv(4, 0), upconv(4, 1), ...,
    upconv(0, 1)`` (indices 0 .. 9) then the heads ``dispconv(0), (1), (2)`` (10 .. 12).
    """

    def __init__(self, max_disp: float, init_disp: float | None = None) -> None:
        super().__init__()
        self.max_disp = max_disp
        blocks: list[nn.Module] = []
        for i in range(4, -1, -1):
            c_in = ENCODER_CHANNELS[-1] if i == 4 else DECODER_CHANNELS[i + 1]
            blocks.append(ConvBlock(c_in, DECODER_CHANNELS[i]))
            skip = ENCODER_CHANNELS[i - 1] if i > 0 else 0
            blocks.append(ConvBlock(DECODER_CHANNELS[i] + skip, DECODER_CHANNELS[i]))
        blocks += [Conv3x3(DECODER_CHANNELS[s], 1) for s in SCALES]
        self.decoder = nn.ModuleList(blocks)
        if init_disp is not None:
            # The heads start near init_disp instead of max_disp / 2: from there a fast
            # optimiser does not overshoot into the sigmoid's flat tail (see Stereodepth).
            share = float(init_disp) / float(max_disp)
            for head in self.decoder[10:]:
                nn.init.constant_(head.conv.bias, math.log(share) - math.log1p(-share))

    def forward(self, features: list[Tensor]) -> list[Tensor]:
        """Encoder features -> disparities (pixels) at 1/4, 1/2 and full size, in that order."""
        x = features[-1]
        heads = {}
        for step, i in enumerate(range(4, -1, -1)):
            x = F.interpolate(self.decoder[2 * step](x), scale_factor=2.0, mode="nearest")
            if i > 0:
                x = torch.cat((x, features[i - 1]), 1)
            x = self.decoder[2 * step + 1](x)
            if i in SCALES:
                heads[i] = torch.sigmoid(self.decoder[10 + i](x)) * self.max_disp
        return [heads[s] for s in sorted(SCALES, reverse=True)]


class Stereodepth(nn.Module):
    """Stereodepth: a monocular depth network that sees both views.

    Args:
        max_disp: the largest disparity the sigmoid head can give, in pixels (192 on KITTI).
        loss_weights: weight of each training output, coarse to fine (3 values); read by the
            training module, not used here.
        init_disp: the disparity (pixels, in (0, max_disp)) the heads output at
            initialisation, by setting their biases to ``logit(init_disp / max_disp)``; None:
            PyTorch's default initialisation (biases near 0, so about ``max_disp / 2``), as in
            the authors' code. Starting far above the proxies' disparities, Adam at 1e-3 drives
            the heads past them into the sigmoid's saturated tail within 5-20 steps, where
            they output 0 and no longer learn (about half of the runs on the synthetic data,
            flipped or not; ``docs/reproducing.md``); a start near the proxies' typical
            disparity avoids that.

    Attributes:
        loss_weights: tuple of 3 floats.
    """

    multiple = MULTIPLE
    export_min_size = MINIMUM

    def __init__(self, max_disp: int = 192, loss_weights: Sequence[float] | None = None,
                 init_disp: float | None = None) -> None:
        super().__init__()
        if max_disp <= 0:
            raise ValueError(f"stereodepth needs max_disp > 0, got {max_disp}")
        if init_disp is not None and not 0 < float(init_disp) < max_disp:
            raise ValueError(f"stereodepth's init_disp must lie in (0, max_disp={max_disp}), "
                             f"got {init_disp}")
        self.max_disp = max_disp
        self.loss_weights = check_loss_weights(loss_weights, (1.0, 1.0, 1.0), "stereodepth")
        self.encoder = ResnetEncoder(in_channels=6)
        self.decoder = DepthDecoder(max_disp, init_disp)

    def forward(self, left: Tensor, right: Tensor) -> list[Tensor]:
        """Disparities of the left view.

        Args:
            left, right: B x 3 x H x W in [0, 1], H and W multiples of 32, at least 64.

        Returns:
            Training: three B x 1 x H x W maps, coarse to fine; eval: ``[finest]``.
        """
        check_stereo_pair(left, right, MULTIPLE, "stereodepth", MINIMUM)
        height, width = left.shape[-2:]
        disparities = self.decoder(self.encoder(torch.cat((left, right), 1)))
        if not self.training:
            return disparities[-1:]
        return [upsample_disparity(d, height, width) for d in disparities]
