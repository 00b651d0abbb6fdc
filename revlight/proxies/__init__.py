"""Proxy sources: what supervises a network when there is no ground truth, one module each.

A proxy source is called with a batch (the batch contract of revlight.data.batch) and returns
proxy disparities B x 1 x H x W of the left view, 0 = no label.
"""

from revlight.registry import Contract

#: The contract of the ``proxy`` kind, checked on every source the registry builds.
CONTRACT = Contract(
    "A proxy source: proxy(batch) -> sparse or dense disparity B x 1 x H x W, 0 = invalid.",
    callable,
    "a callable",
)
