"""PSMNet, the stacked-hourglass version (Chang and Chen, CVPR 2018).

feature extraction -> cost volume -> aggregation -> disparity head:

- features: a residual trunk at 1/4 resolution (``firstconv``, ``layer1`` .. ``layer4``, the
  last one dilated) and spatial pyramid pooling (``branch1`` .. ``branch4``: average pools of
  64, 32, 16 and 8 feature pixels, each upsampled back bilinearly), fused by ``lastconv`` into
  32 channels;
- cost volume: left and shifted right features concatenated, B x 64 x max_disp/4 x H/4 x W/4;
- aggregation: ``dres0``, ``dres1`` and three chained hourglasses, each with its classifier
  (``classif1`` .. ``classif3``), whose scores add up from one hourglass to the next;
- head: each score volume is upsampled trilinearly to max_disp x H x W and regressed by
  soft-argmin over 0 .. max_disp - 1.

Training returns the three maps (coarse to fine: after hourglass 1, 2, 3), eval the last.

Sizes: H and W must be multiples of 16 and max_disp of 16 (the hourglasses halve the 1/4
volume twice in every dimension and upsample back).

Deviation from the original, on purpose: the original pools with fixed 64 x 64 (... 8 x 8)
kernels, so it fails on inputs under 256 px (1/4 features under 64), such as the 192 x 640
training crops of the paper. Here each pooling window is clamped to the feature map,
kernel = stride = min(k, size) per dimension: identical to the original wherever the original
runs (size >= k), and a global average along a dimension that is shorter than the window.
In training, the batch norm after the coarsest branch needs two values per channel: with
batch 1 the 1/4 features must hold two 64-px cells (H or W >= 512); the paper uses batch 2.

Module names are the original's (``feature_extraction.*``, ``dres*``, ``classif*``), so the
authors' checkpoints load as they are. Loss weights: the Reversing README trains PSMNet with
``0.2, 0.6, 1.0`` (coarse to fine); PSMNet's own code uses ``0.5, 0.7, 1.0``.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from revlight.backbones.common import (
    Conv3d,
    check_loss_weights,
    check_max_disp,
    check_stereo_pair,
    concat_volume,
    conv_bn,
    conv_bn_3d,
    conv_bn_relu,
    conv_bn_relu_3d,
    init_msra_,
    regress_full_resolution,
    upconv_bn_3d,
)

#: Inputs and max_disp must be multiples of this.
MULTIPLE = 16


class BasicBlock(nn.Module):
    """PSMNet's residual block: conv-BN-ReLU, conv-BN, plus the (projected) input; no ReLU."""

    def __init__(
        self, inplanes: int, planes: int, stride: int, downsample: nn.Module | None,
        padding: int, dilation: int,
    ) -> None:
        super().__init__()
        self.conv1 = conv_bn_relu(inplanes, planes, 3, stride, padding, dilation)
        self.conv2 = conv_bn(planes, planes, 3, 1, padding, dilation)
        self.downsample = downsample

    def forward(self, x: Tensor) -> Tensor:
        out = self.conv2(self.conv1(x))
        return out + (x if self.downsample is None else self.downsample(x))


class ResidualTrunk(nn.Module):
    """The feature trunk PSMNet and GwcNet share: 1/4 resolution, 3 + 16 + 3 + 3 blocks.

    ``forward`` returns the outputs of layer2 (64 channels), layer3 and layer4 (128 each).
    """

    def __init__(self) -> None:
        super().__init__()
        self.firstconv = nn.Sequential(
            conv_bn(3, 32, 3, 2, 1), nn.ReLU(inplace=True),
            conv_bn(32, 32, 3, 1, 1), nn.ReLU(inplace=True),
            conv_bn(32, 32, 3, 1, 1), nn.ReLU(inplace=True),
        )
        self._inplanes = 32
        self.layer1 = self._make_layer(32, 3, stride=1, dilation=1)
        self.layer2 = self._make_layer(64, 16, stride=2, dilation=1)
        self.layer3 = self._make_layer(128, 3, stride=1, dilation=1)
        self.layer4 = self._make_layer(128, 3, stride=1, dilation=2)

    def _make_layer(self, planes: int, blocks: int, stride: int, dilation: int) -> nn.Sequential:
        downsample = None
        if stride != 1 or self._inplanes != planes:
            downsample = nn.Sequential(
                nn.Conv2d(self._inplanes, planes, 1, stride=stride, bias=False),
                nn.BatchNorm2d(planes),
            )
        layers = [BasicBlock(self._inplanes, planes, stride, downsample, 1, dilation)]
        self._inplanes = planes
        layers += [BasicBlock(planes, planes, 1, None, 1, dilation) for _ in range(1, blocks)]
        return nn.Sequential(*layers)

    def trunk(self, image: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """B x 3 x H x W -> layer2, layer3, layer4 outputs at H/4 x W/4."""
        x = self.layer1(self.firstconv(image))
        l2 = self.layer2(x)
        l3 = self.layer3(l2)
        return l2, l3, self.layer4(l3)


class ClampedAvgPool(nn.Module):
    """Average pooling with kernel = stride = ``min(size, extent)`` in each dimension."""

    def __init__(self, size: int) -> None:
        super().__init__()
        self.size = size

    def forward(self, x: Tensor) -> Tensor:
        kh, kw = min(self.size, x.shape[-2]), min(self.size, x.shape[-1])
        return F.avg_pool2d(x, kernel_size=[kh, kw], stride=[kh, kw])


class SPPFeatures(ResidualTrunk):
    """PSMNet's features: trunk + spatial pyramid pooling -> B x 32 x H/4 x W/4."""

    def __init__(self) -> None:
        super().__init__()
        self.branch1 = self._branch(64)
        self.branch2 = self._branch(32)
        self.branch3 = self._branch(16)
        self.branch4 = self._branch(8)
        self.lastconv = nn.Sequential(
            conv_bn(320, 128, 3, 1, 1), nn.ReLU(inplace=True),
            nn.Conv2d(128, 32, 1, bias=False),
        )

    @staticmethod
    def _branch(size: int) -> nn.Sequential:
        return nn.Sequential(ClampedAvgPool(size), *conv_bn_relu(128, 32, 1, 1, 0))

    def forward(self, image: Tensor) -> Tensor:
        raw, _, skip = self.trunk(image)
        size = skip.shape[-2:]
        pooled = [
            F.interpolate(branch(skip), size=size, mode="bilinear", align_corners=True)
            for branch in (self.branch4, self.branch3, self.branch2, self.branch1)
        ]
        return self.lastconv(torch.cat([raw, skip, *pooled], 1))


class Hourglass(nn.Module):
    """PSMNet's 3-D hourglass: 1/4 -> 1/8 -> 1/16 -> 1/8 -> 1/4, with cross-hourglass skips."""

    def __init__(self, planes: int) -> None:
        super().__init__()
        self.conv1 = conv_bn_relu_3d(planes, planes * 2, 3, 2, 1)
        self.conv2 = conv_bn_3d(planes * 2, planes * 2, 3, 1, 1)
        self.conv3 = conv_bn_relu_3d(planes * 2, planes * 2, 3, 2, 1)
        self.conv4 = conv_bn_relu_3d(planes * 2, planes * 2, 3, 1, 1)
        self.conv5 = upconv_bn_3d(planes * 2, planes * 2)
        self.conv6 = upconv_bn_3d(planes * 2, planes)

    def forward(
        self, x: Tensor, presqu: Tensor | None, postsqu: Tensor | None
    ) -> tuple[Tensor, Tensor, Tensor]:
        pre = self.conv2(self.conv1(x))
        pre = F.relu(pre if postsqu is None else pre + postsqu)
        out = self.conv4(self.conv3(pre))
        post = F.relu(self.conv5(out) + (pre if presqu is None else presqu))
        return self.conv6(post), pre, post


def _classifier() -> nn.Sequential:
    return nn.Sequential(*conv_bn_relu_3d(32, 32, 3, 1, 1), Conv3d(32, 1, 3, padding=1,
                                                                  bias=False))


class PSMNet(nn.Module):
    """Stacked-hourglass PSMNet.

    Args:
        max_disp: disparities 0 .. max_disp - 1 (a multiple of 16; 192 on KITTI).
        loss_weights: weight of each training output, coarse to fine (3 values); read by the
            training module, not used here.

    Attributes:
        loss_weights: tuple of 3 floats.
    """

    #: Input height and width must be multiples of this.
    multiple = MULTIPLE
    #: Its pyramid pools 64 x 64 at 1/4 size: below 256 px it takes the clamped branch,
    #: whose window depends on the size; a dynamic export holds for 256 px and more.
    export_min_size = 256

    def __init__(self, max_disp: int = 192, loss_weights: Sequence[float] | None = None) -> None:
        super().__init__()
        self.max_disp = check_max_disp(max_disp, MULTIPLE, "psmnet")
        self.loss_weights = check_loss_weights(loss_weights, (0.2, 0.6, 1.0), "psmnet")
        self.feature_extraction = SPPFeatures()
        self.dres0 = nn.Sequential(*conv_bn_relu_3d(64, 32, 3, 1, 1),
                                   *conv_bn_relu_3d(32, 32, 3, 1, 1))
        self.dres1 = nn.Sequential(*conv_bn_relu_3d(32, 32, 3, 1, 1),
                                   conv_bn_3d(32, 32, 3, 1, 1))
        self.dres2 = Hourglass(32)
        self.dres3 = Hourglass(32)
        self.dres4 = Hourglass(32)
        self.classif1 = _classifier()
        self.classif2 = _classifier()
        self.classif3 = _classifier()
        init_msra_(self)

    def cost_volume(self, left_features: Tensor, right_features: Tensor) -> Tensor:
        """B x 32 x h x w features of both views -> B x 64 x max_disp/4 x h x w."""
        return concat_volume(left_features, right_features, self.max_disp // 4)

    def aggregate(self, volume: Tensor) -> list[Tensor]:
        """The concatenation volume -> three score volumes B x 1 x D/4 x h x w, coarse to fine.

        As in the original, the third hourglass takes the first one's ``pre`` skip.
        """
        cost0 = self.dres0(volume)
        cost0 = self.dres1(cost0) + cost0
        out1, pre1, post1 = self.dres2(cost0, None, None)
        out1 = out1 + cost0
        out2, _, post2 = self.dres3(out1, pre1, post1)
        out2 = out2 + cost0
        out3, _, _ = self.dres4(out2, pre1, post2)
        out3 = out3 + cost0
        cost1 = self.classif1(out1)
        cost2 = self.classif2(out2) + cost1
        cost3 = self.classif3(out3) + cost2
        return [cost1, cost2, cost3]

    def forward(self, left: Tensor, right: Tensor) -> list[Tensor]:
        """Disparities of the left view.

        Args:
            left, right: B x 3 x H x W in [0, 1], H and W multiples of 16.

        Returns:
            Training: three B x 1 x H x W maps, coarse to fine; eval: ``[finest]``.
        """
        check_stereo_pair(left, right, MULTIPLE, "psmnet")
        height, width = left.shape[-2:]
        volume = self.cost_volume(self.feature_extraction(left), self.feature_extraction(right))
        costs = self.aggregate(volume)
        if not self.training:
            costs = costs[-1:]
        return [regress_full_resolution(c, self.max_disp, height, width) for c in costs]
