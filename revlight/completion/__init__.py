"""Monocular completion networks (MCN): image + sparse disparities -> dense disparities.

Each network is a registered ``completion`` component, one module each; the Lightning module
that trains one on proxies lives beside them.
"""

from revlight.registry import Contract, instance_of

#: The contract of the ``completion`` kind, checked on every network the registry builds.
CONTRACT = Contract(
    "nn.Module; forward(image B x 3 x H x W, sparse B x 1 x H x W with 0 = no point) ->"
    " list of dense disparities B x 1 x H x W, coarse to fine.",
    instance_of("torch.nn:Module"),
    "a torch.nn.Module",
)
