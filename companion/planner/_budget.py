"""What one plan may spend: SLSQP iterations and wall-clock time, shared by every search of the plan.

The deadline reads :func:`budget_clock`: wall time (``time.perf_counter``) on an aircraft, where a plan must
come back in time whatever else the computer is doing. A simulated flight's planning worker reads the worker
process's CPU time instead (:func:`cpu_clock`): the simulated clock already waits for the solve, so the only
effect of machine load on wall time would be to cut plans short, and a test's verdict would then flip with load.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

__all__ = ["Budget", "budget_clock", "cpu_clock"]

_clock: Callable[[], float] = time.perf_counter


def budget_clock() -> float:
    """The clock a plan's deadline is measured on, s (wall time unless inside :func:`cpu_clock`)."""
    return _clock()


@contextmanager
def cpu_clock() -> Iterator[None]:
    """Measure deadlines on this process's CPU time (``time.process_time``) inside the block."""
    global _clock
    previous = _clock
    _clock = time.process_time
    try:
        yield
    finally:
        _clock = previous


@dataclass(slots=True)
class Budget:
    """SLSQP ``iterations`` left and the ``deadline`` (:func:`budget_clock` seconds; ``inf``: none).

    Mutable on purpose: every search of one plan spends from the same budget, and :attr:`exhausted` is the one
    test of "budget spent or past the deadline" (a search then keeps the best it has).
    """

    iterations: int
    deadline: float = math.inf

    @property
    def past_deadline(self) -> bool:
        return budget_clock() > self.deadline

    @property
    def exhausted(self) -> bool:
        """True once the iterations are spent or the deadline has passed."""
        return self.iterations <= 0 or self.past_deadline

    def spend(self, iterations: int) -> None:
        self.iterations -= iterations

    def own(self, iterations: int) -> Budget:
        """A budget of ``iterations`` of its own with the same deadline (a speculative search that may not spend
        much); the caller charges what it spent with :meth:`spend`."""
        return Budget(iterations, self.deadline)
