"""iResNet (Liang et al., CVPR 2018), the PyTorch version of FilippoAleotti/Reversing.

feature extraction -> cost volume -> aggregation -> disparity head, then refinement:

- features (``stem_block``): conv 7 x 7 / 2 (1/2, 64 ch) and 5 x 5 / 2 (1/4, 128 ch), and
  multi-scale shared features at full resolution (both upsampled by transposed convolutions,
  fused by a 1 x 1 conv: 32 ch);
- cost volume: 1-D correlation of the 1/4 features over offsets -40 .. +40 (81 channels),
  concatenated with a 1 x 1 projection of the left features (64 ch);
- aggregation and head (``disparity_estimation``): a DispNet-like encoder down to 1/64 and a
  decoder back to full resolution with a disparity map at every scale (``disp6`` .. ``disp0``);
- refinement (``disparity_refinement``): the right full-resolution features warped by
  ``disp0`` (bilinear, align_corners=True: the released weights come from PyTorch 1.0.1), the
  absolute feature error, ``disp0`` and the left features, with a correlation over -20 .. +20
  of 16-channel 1/2 features; an encoder-decoder gives refined maps at 1/4, 1/2 and full
  resolution (``r_res2``, ``r_res1``, ``r_res0``; despite the names they are disparities,
  not residuals).

The disparity range is fixed by the correlation (+-40 px at 1/4): ``max_disp`` is accepted
for a uniform interface and ignored. Heads have no activation: values are in pixels of the
input at every scale, the coarse ones upsampled bilinearly (align_corners=True).

Training returns six maps, coarse to fine: ``disp2, r_res2`` (1/4), ``disp1, r_res1`` (1/2),
``disp0, r_res0`` (full), each at the input size; eval returns ``[r_res0]``. The authors' code
returned them as ``disp1, r_res1, disp2, r_res2, disp0, r_res0``; the order here follows the
backbone contract (coarse to fine) and matters only for the loss weights.

Sizes: H and W must be multiples of 64 (the estimation encoder reaches 1/64).
Module names are the original's, so the authors' checkpoints load as they are.
Loss weights: not published for iResNet in the authors' code; equal weights (1.0 each).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn

from revlight.backbones.common import (
    check_loss_weights,
    check_stereo_pair,
    conv,
    conv_relu,
    horizontal_correlation,
    init_msra_,
    upsample_disparity,
    image_warp,
)

MULTIPLE = 64
#: Offsets of the two correlations: +-40 px at 1/4, +-20 px at 1/2.
ESTIMATION_RADIUS = 40
REFINEMENT_RADIUS = 20


def _upconv(in_channels: int, out_channels: int, relu: bool = True) -> nn.Sequential:
    """Transposed 4 x 4 convolution, stride 2 (doubles H and W), optionally with ReLU."""
    layers: list[nn.Module] = [nn.ConvTranspose2d(in_channels, out_channels, 4, stride=2,
                                                  padding=1)]
    if relu:
        layers.append(nn.ReLU(inplace=True))
    return nn.Sequential(*layers)


def _head(in_channels: int) -> nn.Sequential:
    """A 3 x 3 disparity head without activation."""
    return nn.Sequential(conv(in_channels, 1, 3, 1, 1))


class StemBlock(nn.Module):
    """Features of one view: (1/2 x 64, 1/4 x 128, full-resolution x 32)."""

    def __init__(self) -> None:
        super().__init__()
        self.conv1 = conv_relu(3, 64, 7, 2, 3)
        self.up_1 = _upconv(64, 32)
        self.conv2 = conv_relu(64, 128, 5, 2, 2)
        self.up_2 = nn.Sequential(nn.ConvTranspose2d(128, 32, 8, stride=4, padding=2),
                                  nn.ReLU(inplace=True))
        self.up_12 = conv_relu(64, 32, 1, 1, 0)

    def forward(self, image: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        conv1 = self.conv1(image)
        conv2 = self.conv2(conv1)
        return conv1, conv2, self.up_12(torch.cat((self.up_1(conv1), self.up_2(conv2)), 1))


class DisparityEstimation(nn.Module):
    """Correlation + left features at 1/4 -> disparities at scales 0 (full) .. 6 (1/64)."""

    #: Decoder levels k = 5 .. 0: (channels of uconv_k, channels of the skip at that level).
    LEVELS = {5: (512, 512), 4: (256, 512), 3: (128, 256), 2: (64, 128), 1: (32, 64),
              0: (32, 32)}

    def __init__(self) -> None:
        super().__init__()
        corr_channels = 2 * ESTIMATION_RADIUS + 1
        self.conv_redir = conv_relu(128, 64, 1, 1, 0)
        self.conv3_1 = nn.Sequential(*conv_relu(corr_channels + 64, 256, 3, 2, 1),
                                     *conv_relu(256, 256, 3, 1, 1))
        self.conv4_1 = nn.Sequential(*conv_relu(256, 512, 3, 2, 1), *conv_relu(512, 512, 3, 1, 1))
        self.conv5_1 = nn.Sequential(*conv_relu(512, 512, 3, 2, 1), *conv_relu(512, 512, 3, 1, 1))
        self.conv6_1 = nn.Sequential(*conv_relu(512, 1024, 3, 2, 1),
                                     *conv_relu(1024, 1024, 3, 1, 1))
        self.disp6 = _head(1024)
        channels = 1024
        for k, (up, skip) in self.LEVELS.items():
            self.add_module(f"udisp{k + 1}", _upconv(1, 1, relu=False))
            self.add_module(f"uconv{k}", _upconv(channels, up))
            self.add_module(f"iconv{k}", conv_relu(up + 1 + skip, up, 3, 1, 1))
            self.add_module(f"disp{k}", _head(up))
            channels = up

    def forward(
        self, conv1a: Tensor, up_1a2a: Tensor, conv2a: Tensor, corr: Tensor
    ) -> list[Tensor]:
        """Returns ``[disp0, disp1, ..., disp6]``: B x 1 x H/2^k x W/2^k."""
        conv3_1 = self.conv3_1(torch.cat((corr, self.conv_redir(conv2a)), 1))
        conv4_1 = self.conv4_1(conv3_1)
        conv5_1 = self.conv5_1(conv4_1)
        features = self.conv6_1(conv5_1)
        skips = {5: conv5_1, 4: conv4_1, 3: conv3_1, 2: conv2a, 1: conv1a, 0: up_1a2a}
        disparity = self.disp6(features)
        disparities = [disparity]
        for k in self.LEVELS:
            up_disparity = getattr(self, f"udisp{k + 1}")(disparity)
            up_features = getattr(self, f"uconv{k}")(features)
            features = getattr(self, f"iconv{k}")(
                torch.cat((up_features, up_disparity, skips[k]), 1))
            disparity = getattr(self, f"disp{k}")(features)
            disparities.append(disparity)
        return disparities[::-1]


class DisparityRefinement(nn.Module):
    """Refines ``disp0`` from the warping error and a second correlation.

    Returns refined disparities at full resolution, 1/2 and 1/4.
    """

    def __init__(self) -> None:
        super().__init__()
        corr_channels = 2 * REFINEMENT_RADIUS + 1
        self.r_conv0 = conv_relu(32 + 1 + 32, 32, 3, 1, 1)
        self.r_conv1 = conv_relu(32, 64, 3, 2, 1)
        self.c_conv1 = conv_relu(64, 16, 3, 1, 1)
        self.r_conv1_1 = conv_relu(64 + corr_channels, 64, 3, 1, 1)
        self.r_conv2 = conv_relu(64, 128, 3, 2, 1)
        self.r_conv2_1 = conv_relu(128, 128, 3, 1, 1)
        self.r_res2 = _head(128)
        self.r_res2_up = _upconv(1, 1, relu=False)
        self.r_uconv1 = _upconv(128, 64)
        self.r_iconv1 = conv_relu(64 + 1 + 64, 64, 3, 1, 1)
        self.r_res1 = _head(64)
        self.r_res1_up = _upconv(1, 1, relu=False)
        self.r_uconv0 = _upconv(64, 32)
        self.r_iconv0 = conv_relu(32 + 1 + 32, 32, 3, 1, 1)
        self.r_res0 = _head(32)

    def forward(
        self, up_1a2a: Tensor, up_1b2b: Tensor, conv1a: Tensor, conv1b: Tensor, disp0: Tensor
    ) -> tuple[Tensor, Tensor, Tensor]:
        warped = image_warp(up_1b2b, disp0, align_corners=True)
        r_conv0 = self.r_conv0(torch.cat(((up_1a2a - warped).abs(), disp0, up_1a2a), 1))
        r_conv1 = self.r_conv1(r_conv0)
        corr = horizontal_correlation(self.c_conv1(conv1a), self.c_conv1(conv1b),
                                      REFINEMENT_RADIUS)
        r_conv1_1 = self.r_conv1_1(torch.cat((r_conv1, corr), 1))
        r_conv2_1 = self.r_conv2_1(self.r_conv2(r_conv1_1))
        r_res2 = self.r_res2(r_conv2_1)
        r_iconv1 = self.r_iconv1(
            torch.cat((self.r_uconv1(r_conv2_1), self.r_res2_up(r_res2), r_conv1_1), 1))
        r_res1 = self.r_res1(r_iconv1)
        r_iconv0 = self.r_iconv0(
            torch.cat((self.r_uconv0(r_iconv1), self.r_res1_up(r_res1), r_conv0), 1))
        return self.r_res0(r_iconv0), r_res1, r_res2


class IResNet(nn.Module):
    """iResNet: correlation, multi-scale estimation, feature-constancy refinement.

    Args:
        max_disp: accepted and ignored (the correlation fixes the range: +-40 px at 1/4).
        loss_weights: weight of each training output, coarse to fine (6 values); read by the
            training module, not used here.

    Attributes:
        loss_weights: tuple of 6 floats.
    """

    multiple = MULTIPLE
    #: At 64 px its 1/64 maps are one pixel, where the graph takes another branch: a dynamic
    #: export holds from 128 px.
    export_min_size = 128

    def __init__(self, max_disp: int = 192, loss_weights: Sequence[float] | None = None) -> None:
        super().__init__()
        self.max_disp = max_disp  # unused by the network; kept for a uniform interface
        self.loss_weights = check_loss_weights(loss_weights, (1.0,) * 6, "iresnet")
        self.stem_block = StemBlock()
        self.disparity_estimation = DisparityEstimation()
        self.disparity_refinement = DisparityRefinement()
        init_msra_(self)

    def forward(self, left: Tensor, right: Tensor) -> list[Tensor]:
        """Disparities of the left view.

        Args:
            left, right: B x 3 x H x W in [0, 1], H and W multiples of 64.

        Returns:
            Training: six B x 1 x H x W maps, coarse to fine; eval: ``[r_res0]``.
        """
        check_stereo_pair(left, right, MULTIPLE, "iresnet")
        height, width = left.shape[-2:]
        conv1a, conv2a, up_1a2a = self.stem_block(left)
        conv1b, conv2b, up_1b2b = self.stem_block(right)
        corr = horizontal_correlation(conv2a, conv2b, ESTIMATION_RADIUS)
        disparities = self.disparity_estimation(conv1a, up_1a2a, conv2a, corr)
        r_res0, r_res1, r_res2 = self.disparity_refinement(up_1a2a, up_1b2b, conv1a, conv1b,
                                                           disparities[0])
        if not self.training:
            return [r_res0]
        coarse_to_fine = [disparities[2], r_res2, disparities[1], r_res1, disparities[0], r_res0]
        return [upsample_disparity(d, height, width) for d in coarse_to_fine]
