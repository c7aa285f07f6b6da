"""The simulator's one clock: real time scaled by ``speedup``, or a manual clock that tests advance by hand.

Every piece of timing in the simulator (physics steps, message streams, offboard/guided timeouts) reads
``clock.now_s()`` and waits with ``await clock.sleep_until(t_s)``; nothing else looks at the wall clock. The time
is *simulation* time in seconds since the simulator started, and it is what ``time_boot_ms`` reports.
"""

from __future__ import annotations

import asyncio
import heapq
import itertools
import math
import time
from typing import Protocol

from companion.errors import ConfigError

__all__ = ["Clock", "ManualClock", "ScaledClock"]


class Clock(Protocol):
    """What the simulator needs from a clock."""

    def now_s(self) -> float:
        """Simulation time, s."""
        ...

    async def sleep_until(self, t_s: float) -> None:
        """Return once simulation time has reached ``t_s``."""
        ...


class ScaledClock:
    """Simulation time = ``speedup`` x monotonic wall time since construction."""

    def __init__(self, speedup: float = 1.0) -> None:
        if not (isinstance(speedup, int | float) and math.isfinite(speedup) and 0.0 < speedup <= 1000.0):
            raise ConfigError("speedup", f"must be a number in (0, 1000], got {speedup!r}")
        self.speedup = float(speedup)
        self._t0 = time.monotonic()

    def now_s(self) -> float:
        return (time.monotonic() - self._t0) * self.speedup

    async def sleep_until(self, t_s: float) -> None:
        delay_s = (t_s - self.now_s()) / self.speedup
        await asyncio.sleep(max(0.0, delay_s))


class ManualClock:
    """A clock that only moves when a test calls :meth:`advance` (sleepers wake in deadline order)."""

    def __init__(self, t_s: float = 0.0) -> None:
        self._t_s = float(t_s)
        self._sleepers: list[tuple[float, int, asyncio.Future[None]]] = []
        self._counter = itertools.count()

    def now_s(self) -> float:
        return self._t_s

    async def sleep_until(self, t_s: float) -> None:
        if t_s <= self._t_s:
            await asyncio.sleep(0)
            return
        fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        heapq.heappush(self._sleepers, (t_s, next(self._counter), fut))
        await fut

    async def advance(self, dt_s: float, *, step_s: float = 0.01) -> None:
        """Move time forward by ``dt_s`` in steps of at most ``step_s``, letting woken tasks run at each step."""
        end_s = self._t_s + dt_s
        while True:
            self._t_s = min(end_s, self._t_s + step_s)
            while self._sleepers and self._sleepers[0][0] <= self._t_s:
                _, _, fut = heapq.heappop(self._sleepers)
                if not fut.done():
                    fut.set_result(None)
            for _ in range(5):
                await asyncio.sleep(0)
            if self._t_s >= end_s:
                return
