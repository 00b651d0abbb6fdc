"""Confidence filters: matching -> bool mask of the pixels to keep, one module each."""

import types
from typing import Any

from revlight.registry import Contract


def taking_arrays(built: Any) -> Any:
    """A built filter that takes numpy arrays and paths as ``left`` and ``right`` too: the
    built-in filters do already (``revlight.accepts_arrays``); a plugin's class gets its
    ``__call__`` decorated the same way, once (instances stay of their class), and a plain
    function is wrapped. Anything else is returned as it is."""
    from revlight.matching.base import accepts_arrays

    if isinstance(built, types.FunctionType):  # filter(matching, left, right, ...): the
        return accepts_arrays(built)           # matching stands where a method's self does
    call = getattr(type(built), "__call__", None)
    if isinstance(call, types.FunctionType) and not getattr(call, "accepts_arrays", False):
        type(built).__call__ = accepts_arrays(call)
    return built


#: The contract of the ``filter`` kind, checked on every filter the registry builds; a
#: plugin's filter built by the registry takes arrays too (:func:`taking_arrays`).
CONTRACT = Contract(
    "filter(matching, left, right, matcher) -> bool mask B x 1 x H x W (True = keep).",
    callable,
    "a callable",
    adapt=taking_arrays,
)
