"""A stop asked for by a signal (SIGTERM, what a cluster scheduler sends before it kills a
job): the long tasks end at their next safe point instead of running on.

:func:`install` (the app's entry does it) makes SIGTERM set :data:`requested`, beside any
handler already there; the tasks call :func:`check` where stopping loses nothing (before a
frame of a per-frame task, between a pipeline's stages), which raises :class:`Stopped`.
The trainings stop through Lightning's own handling (the step ends, then its
``SIGTERMException``); the app turns both into one line and exit status 143 (128 + 15, a
process ended by SIGTERM). What was written stays: outputs are written whole, and the same
command resumes.
"""

from __future__ import annotations

import signal
import threading
from typing import Any

#: Set when a stop was asked for.
requested = threading.Event()
#: The exit status of a run a signal stopped.
EXIT_STATUS = 128 + signal.SIGTERM


class Stopped(Exception):
    """A task ended at a safe point because a stop was asked for."""


def _handler(previous: Any) -> Any:
    def handle(signum: int, frame: Any) -> None:
        requested.set()
        if callable(previous):
            previous(signum, frame)

    handle.asks_for_a_stop = True
    return handle


def install() -> None:
    """Make SIGTERM ask for a stop (in the main thread; elsewhere nothing is installed)."""
    if threading.current_thread() is not threading.main_thread():
        return
    previous = signal.getsignal(signal.SIGTERM)
    if getattr(previous, "asks_for_a_stop", False):
        return  # installed already
    signal.signal(signal.SIGTERM, _handler(previous))


def check(where: str) -> None:
    """Raise :class:`Stopped` if a stop was asked for; ``where`` names the point reached."""
    if requested.is_set():
        raise Stopped(f"stopped by SIGTERM {where}")
