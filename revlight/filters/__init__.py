"""Confidence filters: matching -> bool mask of the pixels to keep, one module each."""
