"""Dataset readers, one module per dataset layout; all built on StereoDataset (base)."""
