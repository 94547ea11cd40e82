"""Wall-clock time per named stage of a run (``gearnet predict``'s profile, ``make bench``).

>>> timer = StageTimer()
>>> with timer("read"):
...     pass
>>> sorted(timer.seconds)
['read']

Code that can be profiled takes an optional timer and uses :func:`stage`, which is a no-op
without one, so the profiled path is the path that runs.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator

__all__ = ["StageTimer", "stage"]


class StageTimer:
    """Seconds spent in each stage (summed over repeated entries), in first-entry order."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    @contextlib.contextmanager
    def __call__(self, name: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t0

    def total(self) -> float:
        """Seconds over all stages timed so far.

        Returns
        -------
        float
            The sum of :attr:`seconds` [s].
        """
        return sum(self.seconds.values())


def stage(timer: StageTimer | None, name: str):
    """``timer(name)``, or a context that does nothing when ``timer`` is None."""
    return contextlib.nullcontext() if timer is None else timer(name)
