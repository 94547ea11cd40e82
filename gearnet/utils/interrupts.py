"""Termination signals as clean exits: the writers' cleanup runs, worker processes stay quiet.

By default SIGTERM kills a Python process on the spot: no ``finally`` block or ``with`` exit
runs, so a writer's temporary file stays behind, and the worker processes of a
:class:`multiprocessing.Pool`, orphaned, print ``BrokenPipeError`` tracebacks when they try to
hand back their results.  :func:`exit_on_termination` turns SIGTERM (and SIGHUP) in the main
process into a :class:`Terminated` exception instead, so every context manager unwinds: the
store writer removes its temporary file and the pool terminates its workers.  A signal that
arrives while Python runs a finaliser (a weakref callback, ``__del__``) has its exception
swallowed ("Exception ignored in ..."); the signal is therefore also remembered, and long
writers call :func:`raise_if_terminated` at each step (the store writer does, on every append
and before its final rename), so it still stops them.

:func:`quiet_worker` is for pool initialisers: a worker ignores SIGINT (Ctrl-C reaches the whole
process group; the parent alone decides to stop) and dies silently on SIGTERM (the signal
:meth:`multiprocessing.pool.Pool.terminate` sends).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["Terminated", "exit_on_termination", "raise_if_terminated", "quiet_pool", "quiet_worker"]

HANDLED_SIGNALS = tuple(s for s in (getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)) if s)
# The signal received inside an exit_on_termination() block, until the block ends.
_received: list[int] = []


class Terminated(SystemExit):
    """Raised in the main thread when a termination signal arrives; exit status 128 + signal."""

    def __init__(self, signum: int) -> None:
        super().__init__(128 + int(signum))
        self.signum = int(signum)
        self.signal_name = signal.Signals(signum).name


@contextlib.contextmanager
def exit_on_termination() -> Iterator[None]:
    """Within the block, SIGTERM/SIGHUP raise :class:`Terminated` (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        _received.append(signum)
        raise Terminated(signum)

    previous = {s: signal.signal(s, handler) for s in HANDLED_SIGNALS}
    try:
        yield
        raise_if_terminated()
    finally:
        for s, old in previous.items():
            signal.signal(s, old)
        _received.clear()


def raise_if_terminated() -> None:
    """Raise :class:`Terminated` if a termination signal arrived in the current block."""
    if _received:
        raise Terminated(_received[0])


def quiet_pool(context, processes: int, **kwargs):
    """``context.Pool(processes, **kwargs)`` whose workers start with SIGINT ignored.

    A process started by ``spawn`` runs a fresh interpreter, which installs Python's own SIGINT
    handler, so a Ctrl-C while the workers still import (before any initializer runs) would
    print a ``KeyboardInterrupt`` traceback from each.  An ignored signal stays ignored across
    exec: the pool is therefore created with SIGINT ignored, then the caller's handler is
    restored.  Use the pool as a context manager, as usual.
    """
    if threading.current_thread() is not threading.main_thread():
        return context.Pool(processes, **kwargs)
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        return context.Pool(processes, **kwargs)
    finally:
        signal.signal(signal.SIGINT, previous)


def quiet_worker() -> None:
    """Signal dispositions for a worker process: ignore SIGINT, default (silent death) on SIGTERM."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "SIGTERM"):
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
