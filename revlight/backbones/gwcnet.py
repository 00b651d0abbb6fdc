"""GwcNet-gc (Guo, Yang, Yang, Wang and Li, CVPR 2019): group-wise correlation stereo.

feature extraction -> cost volume -> aggregation -> disparity head:

- features: PSMNet's residual trunk at 1/4 resolution (no pyramid pooling); the outputs of
  layer2, layer3 and layer4 concatenated (320 channels) feed the correlation, and
  ``lastconv`` reduces them to 12 channels for the concatenation volume;
- cost volume: group-wise correlation with 40 groups (8 channels each) stacked with the
  concatenation volume of the 12-channel features: B x 64 x max_disp/4 x H/4 x W/4;
- aggregation: ``dres0``, ``dres1`` (residual) and three chained hourglasses with 1 x 1 x 1
  skip projections (``redir1``, ``redir2``);
- head: ``classif1`` .. ``classif3`` give score volumes, upsampled trilinearly to
  max_disp x H x W and regressed by soft-argmin over 0 .. max_disp - 1.

Outputs: the authors' version (FilippoAleotti/Reversing) returns the three hourglass maps in
training (coarse to fine) and the last one in eval; GwcNet's own code also supervises
``classif0`` on the volume before the hourglasses, returning four maps. ``num_outputs`` picks
3 (default, the paper's) or 4 (the original GwcNet's). With 3, ``classif0`` is kept (the
checkpoints hold it) but not run, and frozen (no gradient reaches it; DDP needs no search for
unused parameters): the authors' code ran it and dropped its result.

Sizes: H, W and max_disp must be multiples of 16.

Loss weights: GwcNet's code weighs its four outputs 0.5, 0.5, 0.7, 1.0; for the three of the
Reversing version the last three, 0.5, 0.7, 1.0.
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
    conv_bn_relu_3d,
    groupwise_correlation_volume,
    init_msra_,
    regress_full_resolution,
    upconv_bn_3d,
)
from revlight.backbones.psmnet import ResidualTrunk

MULTIPLE = 16
NUM_GROUPS = 40
CONCAT_CHANNELS = 12
DEFAULT_LOSS_WEIGHTS = {3: (0.5, 0.7, 1.0), 4: (0.5, 0.5, 0.7, 1.0)}


class GwcFeatures(ResidualTrunk):
    """GwcNet's features: (B x 320 x H/4 x W/4 for correlation, B x 12 x H/4 x W/4)."""

    def __init__(self) -> None:
        super().__init__()
        self.lastconv = nn.Sequential(
            conv_bn(320, 128, 3, 1, 1), nn.ReLU(inplace=True),
            nn.Conv2d(128, CONCAT_CHANNELS, 1, bias=False),
        )

    def forward(self, image: Tensor) -> tuple[Tensor, Tensor]:
        gwc = torch.cat(self.trunk(image), 1)
        return gwc, self.lastconv(gwc)


class Hourglass(nn.Module):
    """GwcNet's hourglass: channels x2 then x4 going down, 1 x 1 x 1 projected skips."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.conv1 = conv_bn_relu_3d(channels, channels * 2, 3, 2, 1)
        self.conv2 = conv_bn_relu_3d(channels * 2, channels * 2, 3, 1, 1)
        self.conv3 = conv_bn_relu_3d(channels * 2, channels * 4, 3, 2, 1)
        self.conv4 = conv_bn_relu_3d(channels * 4, channels * 4, 3, 1, 1)
        self.conv5 = upconv_bn_3d(channels * 4, channels * 2)
        self.conv6 = upconv_bn_3d(channels * 2, channels)
        self.redir1 = conv_bn_3d(channels, channels, 1, 1, 0)
        self.redir2 = conv_bn_3d(channels * 2, channels * 2, 1, 1, 0)

    def forward(self, x: Tensor) -> Tensor:
        conv2 = self.conv2(self.conv1(x))
        conv4 = self.conv4(self.conv3(conv2))
        conv5 = F.relu(self.conv5(conv4) + self.redir2(conv2))
        return F.relu(self.conv6(conv5) + self.redir1(x))


def _classifier() -> nn.Sequential:
    return nn.Sequential(*conv_bn_relu_3d(32, 32, 3, 1, 1), Conv3d(32, 1, 3, padding=1,
                                                                  bias=False))


class GwcNet(nn.Module):
    """GwcNet-gc: group-wise correlation (40 groups) + concatenation volume.

    Args:
        max_disp: disparities 0 .. max_disp - 1 (a multiple of 16; 192 on KITTI).
        num_outputs: maps returned in training: 3 (the authors' version) or 4 (GwcNet's,
            adding ``classif0``'s map first).
        loss_weights: one weight per training output, coarse to fine; read by the training
            module, not used here.

    Attributes:
        loss_weights: tuple of ``num_outputs`` floats.
    """

    multiple = MULTIPLE

    def __init__(
        self, max_disp: int = 192, num_outputs: int = 3,
        loss_weights: Sequence[float] | None = None,
    ) -> None:
        super().__init__()
        self.max_disp = check_max_disp(max_disp, MULTIPLE, "gwcnet")
        if num_outputs not in DEFAULT_LOSS_WEIGHTS:
            raise ValueError(f"gwcnet returns 3 or 4 maps in training, got num_outputs="
                             f"{num_outputs}")
        self.num_outputs = num_outputs
        self.loss_weights = check_loss_weights(loss_weights, DEFAULT_LOSS_WEIGHTS[num_outputs],
                                               "gwcnet")
        self.feature_extraction = GwcFeatures()
        self.dres0 = nn.Sequential(*conv_bn_relu_3d(NUM_GROUPS + 2 * CONCAT_CHANNELS, 32, 3, 1, 1),
                                   *conv_bn_relu_3d(32, 32, 3, 1, 1))
        self.dres1 = nn.Sequential(*conv_bn_relu_3d(32, 32, 3, 1, 1),
                                   conv_bn_3d(32, 32, 3, 1, 1))
        self.dres2 = Hourglass(32)
        self.dres3 = Hourglass(32)
        self.dres4 = Hourglass(32)
        self.classif0 = _classifier().requires_grad_(num_outputs == 4)  # unused with 3
        self.classif1 = _classifier()
        self.classif2 = _classifier()
        self.classif3 = _classifier()
        init_msra_(self)

    def cost_volume(
        self, left_features: tuple[Tensor, Tensor], right_features: tuple[Tensor, Tensor]
    ) -> Tensor:
        """Both views' (correlation, concatenation) features -> B x 64 x D/4 x h x w."""
        batch, _, height, width = left_features[0].shape
        num_disp = self.max_disp // 4
        # Both parts are written into one volume: no concatenation copy.
        volume = left_features[0].new_empty(batch, NUM_GROUPS + 2 * CONCAT_CHANNELS, num_disp,
                                            height, width)
        groupwise_correlation_volume(left_features[0], right_features[0], num_disp, NUM_GROUPS,
                                     out=volume[:, :NUM_GROUPS])
        concat_volume(left_features[1], right_features[1], num_disp, out=volume[:, NUM_GROUPS:])
        return volume

    def aggregate(self, volume: Tensor) -> list[Tensor]:
        """The volume -> the hourglass outputs B x 32 x D/4 x h x w, with cost0 first."""
        cost0 = self.dres0(volume)
        cost0 = self.dres1(cost0) + cost0
        out1 = self.dres2(cost0)
        out2 = self.dres3(out1)
        return [cost0, out1, out2, self.dres4(out2)]

    def forward(self, left: Tensor, right: Tensor) -> list[Tensor]:
        """Disparities of the left view.

        Args:
            left, right: B x 3 x H x W in [0, 1], H and W multiples of 16.

        Returns:
            Training: ``num_outputs`` B x 1 x H x W maps, coarse to fine; eval: ``[finest]``.
        """
        check_stereo_pair(left, right, MULTIPLE, "gwcnet")
        height, width = left.shape[-2:]
        volume = self.cost_volume(self.feature_extraction(left), self.feature_extraction(right))
        stages = self.aggregate(volume)
        heads = [self.classif0, self.classif1, self.classif2, self.classif3]
        first = 4 - self.num_outputs if self.training else 3
        return [
            regress_full_resolution(heads[i](stages[i]), self.max_disp, height, width)
            for i in range(first, 4)
        ]
