"""SIGTERM stops a command as Ctrl-C does.

A command started by a job runner, ``nohup`` or a background shell job may have SIGINT
ignored, and a service manager stops it with SIGTERM, whose default ends the process at
once: no ``finally`` runs, a viewer server may outlive it and a file may be left
half-written. Turned into an exception in the main thread, SIGTERM takes the same way
out as Ctrl-C (servers close, temporaries are removed, the port is freed).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived: stop as on Ctrl-C (a ``KeyboardInterrupt``, so every handler of
    Ctrl-C handles it too)."""


def _raise_terminated(signum: int, frame) -> None:
    raise Terminated(f"signal {signal.Signals(signum).name}")


@contextlib.contextmanager
def stop_on_sigterm() -> Iterator[None]:
    """While inside, SIGTERM raises ``Terminated`` in the main thread; the handler that
    was there before comes back after. Elsewhere than the main thread (where Python lets
    no handler be set) nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, before)


def exit_status(stop: KeyboardInterrupt) -> int:
    """The shell's status for a command stopped by a signal: 128 + its number."""
    return 128 + (signal.SIGTERM if isinstance(stop, Terminated) else signal.SIGINT)
