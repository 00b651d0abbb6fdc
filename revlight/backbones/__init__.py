"""Deep stereo backbones, registered as kind ``backbone``, and loading their checkpoints.

Every backbone is an ``nn.Module`` built with keyword arguments (``max_disp`` at least) whose
``forward(left, right)`` takes B x 3 x H x W images in [0, 1] and returns a list of
B x 1 x H x W disparities at the input size: all its outputs, coarse to fine, in training
mode, the finest alone in eval mode. Each needs H and W to be multiples of its ``multiple``
attribute and raises ValueError otherwise. ``loss_weights`` holds one weight per training
output, for the training module.

- ``stereodepth`` (:mod:`.stereodepth`): monodepth2's ResNet-18 on the stacked pair; 32,
  and at least 64.
- ``psmnet`` (:mod:`.psmnet`): stacked-hourglass PSMNet; 16.
- ``gwcnet`` (:mod:`.gwcnet`): GwcNet-gc; 16.
- ``iresnet`` (:mod:`.iresnet`): iResNet; 64.

:mod:`.common` holds the shared pieces (layers, cost volumes, soft-argmin, warping);
:mod:`.loading` reads the authors' released checkpoints and revlight's
(``revlight.load_backbone``); :mod:`.export` writes TorchScript and ONNX.
Nothing is imported here, so that listing components stays fast.
"""

from revlight.registry import Contract, instance_of

#: The contract of the ``backbone`` kind, checked on every network the registry builds.
CONTRACT = Contract(
    "nn.Module; forward(left, right) -> list of disparities B x 1 x H x W at full"
    " resolution, coarse to fine in training mode, the finest alone in eval mode.",
    instance_of("torch.nn:Module"),
    "a torch.nn.Module",
)
