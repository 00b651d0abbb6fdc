"""Dataset readers, one module per dataset layout; all built on StereoDataset (base)."""

from revlight.registry import Contract, instance_of

#: The contract of the ``dataset`` kind, checked on every dataset the registry builds.
CONTRACT = Contract(
    "A torch.utils.data.Dataset of samples in the batch contract (left, right, gt, ...).",
    instance_of("torch.utils.data:Dataset"),
    "a torch.utils.data.Dataset",
)
