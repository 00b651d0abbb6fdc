"""Confidence filters: matching -> bool mask of the pixels to keep, one module each."""

import functools
import types
from typing import Any

from revlight.registry import Contract


def taking_arrays(built: Any) -> Any:
    """A built filter that takes numpy arrays and paths as ``left`` and ``right`` too: the
    built-in filters do already (``revlight.accepts_arrays``); a plugin's class gets its
    ``__call__`` decorated the same way, once (instances stay of their class), and a plain
    function is wrapped. Anything else is returned as it is."""
    from revlight.matching.base import as_image

    if isinstance(built, types.FunctionType):
        if getattr(built, "accepts_arrays", False):
            return built

        @functools.wraps(built)
        def filter_(matching: Any, left: Any, right: Any, *args: Any, **kwargs: Any) -> Any:
            return built(matching, as_image(left, "left") if left is not None else None,
                         as_image(right, "right") if right is not None else None,
                         *args, **kwargs)

        filter_.accepts_arrays = True  # type: ignore[attr-defined]
        return filter_
    call = getattr(type(built), "__call__", None)
    if isinstance(call, types.FunctionType) and not getattr(call, "accepts_arrays", False):
        from revlight.matching.base import accepts_arrays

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
