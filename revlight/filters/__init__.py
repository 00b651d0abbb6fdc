"""Confidence filters: matching -> bool mask of the pixels to keep, one module each."""

from revlight.registry import Contract

#: The contract of the ``filter`` kind, checked on every filter the registry builds.
CONTRACT = Contract(
    "filter(matching, left, right, matcher) -> bool mask B x 1 x H x W (True = keep).",
    callable,
    "a callable",
)
