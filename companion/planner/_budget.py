"""What one plan may spend: SLSQP iterations and wall-clock time, shared by every search of the plan."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

__all__ = ["Budget"]


@dataclass(slots=True)
class Budget:
    """SLSQP ``iterations`` left and the ``deadline`` (``time.perf_counter()`` seconds; ``inf``: none).

    Mutable on purpose: every search of one plan spends from the same budget, and :attr:`exhausted` is the one
    test of "budget spent or past the deadline" (a search then keeps the best it has).
    """

    iterations: int
    deadline: float = math.inf

    @property
    def past_deadline(self) -> bool:
        return time.perf_counter() > self.deadline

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
