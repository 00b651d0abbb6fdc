"""Proxy sources: what supervises a network when there is no ground truth, one module each.

A proxy source is called with a batch (the batch contract of revlight.data.batch) and returns
proxy disparities B x 1 x H x W of the left view, 0 = no label.
"""
