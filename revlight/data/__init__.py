"""Data: file IO, dataset readers, the synthetic dataset, the batch contract, the DataModule."""
