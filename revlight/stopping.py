"""A stop asked for by a signal: SIGTERM (what a cluster scheduler sends before it kills a
job) or SIGINT (Ctrl+C). The long tasks end at their next safe point instead of running on,
or of dying in the middle of a write.

:func:`install` (the app's entry does it) makes both signals set :data:`requested`, beside
any handler already there; the tasks call :func:`check` where stopping loses nothing (before
a frame of a per-frame task, between a pipeline's stages, at the end of a training step:
:class:`StopAtStepEnd`), which raises :class:`Stopped`. Lightning's own SIGTERM handling (the
step ends, then its ``SIGTERMException``) ends a training too. The app turns both into one
line and the exit status of the signal, 128 + its number: 143 for SIGTERM, 130 for SIGINT.
A second Ctrl+C interrupts at once, as Python does by default. What was written stays:
outputs are written whole, and the same command resumes.
"""

from __future__ import annotations

import signal
import threading
from typing import Any

#: Set when a stop was asked for.
requested = threading.Event()
#: The signals that ask for a stop.
SIGNALS = (signal.SIGTERM, signal.SIGINT)
#: The exit status of a run SIGTERM stopped (SIGINT's is 130).
EXIT_STATUS = 128 + signal.SIGTERM
_received: list[int] = []


class Stopped(Exception):
    """A task ended at a safe point because a stop was asked for (``status``: the exit
    status of the signal)."""

    def __init__(self, message: str, status: int = EXIT_STATUS) -> None:
        super().__init__(message)
        self.status = status


def _handler(previous: Any) -> Any:
    def handle(number: int, frame: Any) -> None:
        if number == signal.SIGINT and requested.is_set() and signal.SIGINT in _received:
            raise KeyboardInterrupt  # the second Ctrl+C: now
        _received.append(number)
        requested.set()
        if callable(previous) and previous is not signal.default_int_handler:
            previous(number, frame)

    handle.asks_for_a_stop = True
    return handle


def install() -> None:
    """Make SIGTERM and SIGINT ask for a stop (in the main thread; elsewhere nothing is
    installed)."""
    if threading.current_thread() is not threading.main_thread():
        return
    for signum in SIGNALS:
        previous = signal.getsignal(signum)
        if getattr(previous, "asks_for_a_stop", False):
            continue  # installed already
        signal.signal(signum, _handler(previous))


def signal_name() -> str:
    """The name of the first signal that asked for a stop (SIGTERM where none did)."""
    return signal.Signals(_received[0]).name if _received else "SIGTERM"


def exit_status() -> int:
    """128 + the number of the first signal that asked for a stop (143 where none did)."""
    return 128 + (_received[0] if _received else signal.SIGTERM)


def check(where: str) -> None:
    """Raise :class:`Stopped` if a stop was asked for; ``where`` names the point reached."""
    if requested.is_set():
        raise Stopped(f"stopped by {signal_name()} {where}", exit_status())


def step_end_check() -> Any:
    """A Lightning callback that ends a training at the end of the step a stop was asked in
    (the checkpoints written so far are whole; the same command resumes from the last)."""
    import lightning as L

    class StopAtStepEnd(L.Callback):
        def on_train_batch_end(self, trainer: Any, *args: Any) -> None:
            check(f"at the end of training step {trainer.global_step}")

    return StopAtStepEnd()
