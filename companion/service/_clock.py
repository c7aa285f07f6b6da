"""The service's clock: real monotonic time on an aircraft, or the simulator's time in lockstep.

Everything in the service that is timed (the setpoint and heartbeat timers, every timeout and staleness check
of the core, the planning-latency budget) reads one clock, ``clock.now_s()``, and waits with
``await clock.sleep_until(t_s)``. Two clocks:

- :class:`MonotonicClock` (``companion run``): ``(time.monotonic() - t0) * speedup``. Unchanged from before.
- :class:`LockstepFollower` (simulated flights): the simulator is the time master and this clock only moves
  when the simulator says so. This is how PX4's and ArduPilot's SITL keep their flight code in step with the
  physics, so that a busy host slows a simulated flight down instead of bending it:

  * PX4 (``PX4/PX4-Autopilot: src/modules/simulation/simulator_mavlink/SimulatorMavlink.cpp``,
    ``handle_message_hil_sensor``): every HIL_SENSOR from the simulator sets PX4's ``CLOCK_MONOTONIC`` to its
    ``time_usec`` (``px4_clock_settime``) and reports progress to the lockstep scheduler
    (``px4_lockstep_progress``); PX4 answers each step with HIL_ACTUATOR_CONTROLS
    (``actuator_controls_from_outputs``, ``flags |= 1`` when built with ``ENABLE_LOCKSTEP_SCHEDULER``), and the
    simulator does not step its physics until that answer is in.
  * ArduPilot's JSON backend (``ArduPilot/ardupilot: libraries/SITL/examples/JSON/readme.md``): ArduPilot sends
    one servo frame per step (``frame_rate``, an incrementing ``frame_count``) and waits for the physics
    backend's reply, whose ``timestamp`` is the simulation time ArduPilot's clock follows; with no reply it
    re-sends the same frame (after 10 s) rather than move on.

  Here the simulator sends **HIL_SENSOR** (``time_usec`` = the simulation time, the tick) after the frames of
  each step, and this clock answers each tick with **HIL_ACTUATOR_CONTROLS** (the ack: ``time_usec`` = the tick
  it has caught up to, ``flags`` bit 0 = lockstep as in PX4, bit 1 = leaving), carrying in ``controls[0]`` the
  seconds until its next timer is due and in ``controls[1]`` the seconds it may run ahead before it must see a
  result it is waiting for (NaN: no limit). The simulator advances to the earliest of its own next event, every
  follower's next timer and every follower's limit, and only once every follower has acknowledged the current
  step. Both go over the MAVLink link itself, so the ordering of UDP on one path keeps every frame of a step
  ahead of the tick that ends it (frames are buffered and handed to the service at the tick's time, which
  makes the stamps deterministic). Unlike PX4's offboard link (wall-clock), the companion itself follows the
  simulation: that is what issue 13 asks for.

What lockstep means for planning: the planner runs in a worker process for as long as it takes (wall time), and
its latency budget is computed from the measured solve time, as on an aircraft (the service runs with
``speedup = 1`` in lockstep, so every budget is in real seconds of vehicle time). While a solve runs, the
vehicle's time may run no faster than wall time (the follower's hold moves with the wall clock and is re-sent
every 10 ms), and the plan lands in the core at exactly *submission time + measured solve time* of vehicle time
(:meth:`LockstepFollower.solve_finished` waits for that tick). So the planning latency in a simulated flight is
the measured solve time, as today, but no longer the solve time *times the speed-up*, nor stretched by a
host that is too busy to step the simulator: on a loaded machine the simulator simply gets there later in
wall time. A flight then depends on load only through the solve time itself, which the budget absorbs.
"""

from __future__ import annotations

import asyncio
import contextlib
import heapq
import itertools
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from pymavlink.dialects.v20 import common as mavlink

from sitl_bridge._lockstep import TICK_MSG_ID, decode_lockstep, encode_ack, lockstep_msgid

__all__ = ["Clock", "LockstepFollower", "MonotonicClock"]

log = logging.getLogger("companion.service")
#: While a solve runs, the follower re-sends its (growing) hold this often, wall seconds.
_SOLVE_POKE_WALL_S = 0.01


# ---------------------------------------------------------------- clocks


class Clock(Protocol):
    """What the service needs from a clock (service seconds)."""

    lockstep: bool

    def now_s(self) -> float: ...
    async def sleep_until(self, t_s: float) -> None: ...
    def wrap(self, transport: Any) -> Any: ...
    def poke(self) -> None: ...
    def solve_started(self) -> Any: ...
    async def solve_finished(self, solve: Any, wall_s: float | None) -> None: ...
    async def close(self) -> None: ...


class MonotonicClock:
    """``(time.monotonic() - t0) * speedup``: the service's clock on an aircraft (``companion run``)."""

    lockstep = False

    def __init__(self, speedup: float = 1.0) -> None:
        self.speedup = float(speedup)
        self._t0 = time.monotonic()

    def now_s(self) -> float:
        return (time.monotonic() - self._t0) * self.speedup

    async def sleep_until(self, t_s: float) -> None:
        await asyncio.sleep(max(0.0, (t_s - self.now_s()) / self.speedup))

    def wrap(self, transport: Any) -> Any:
        return transport

    def poke(self) -> None:
        pass

    def solve_started(self) -> Any:
        return None

    async def solve_finished(self, solve: Any, wall_s: float | None) -> None:
        pass

    async def close(self) -> None:
        pass


@dataclass(slots=True)
class _Solve:
    t_s: float  # service time at submission
    wall0_s: float  # time.monotonic() at submission
    wall_s: float | None = None  # the measured solve time, once it is in


class LockstepFollower:
    """The simulator's time, followed step by step (see the module header).

    ``wrap(transport)`` returns a transport that takes the simulator's ticks out of the byte stream, buffers
    every other frame until the tick that ends its step, and answers each tick once the timers due by then
    have run. :meth:`solve_started` / :meth:`solve_finished` bracket a plan's solve (see the module header).
    """

    lockstep = True

    def __init__(
        self, *, system_id: int = 1, component_id: int = 191, yields: int = 3, fallback_wall_s: float = 0.5
    ) -> None:
        self._mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._t_us = 0
        self._sleepers: list[tuple[float, int, asyncio.Future[None]]] = []
        self._counter = itertools.count()
        self._yields = yields
        self._fallback_wall_s = fallback_wall_s
        self._solves: list[_Solve] = []
        self._reported_next_s = math.inf
        self._in_tick = False
        self._left = False
        self._poke_handle: asyncio.TimerHandle | None = None
        self.ticks = 0
        self.bad_ticks = 0
        self.foreign_ticks = 0  # lockstep frames from another address than the simulator's: not ticks
        self.would_be_late = 0
        self._transport: _LockstepTransport | None = None

    # the Clock protocol
    def now_s(self) -> float:
        return self._t_us * 1e-6

    def _due(self, t_s: float) -> bool:
        """Whether ``t_s`` has come (ticks are whole microseconds: a time rounds to its tick)."""
        return t_s * 1e6 <= self._t_us + 0.5

    async def sleep_until(self, t_s: float) -> None:
        if self._due(t_s):
            await asyncio.sleep(0)
            return
        fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        earlier = t_s < self._reported_next_s
        heapq.heappush(self._sleepers, (t_s, next(self._counter), fut))
        if earlier and not self._in_tick:  # (a timer that started between ticks: tell the simulator now)
            self._send_ack()
        await fut

    def wrap(self, transport: Any) -> Any:
        self._transport = _LockstepTransport(transport, self)
        return self._transport

    def poke(self) -> None:
        """Send a fresh ack for the current step (the hold may have moved)."""
        self._send_ack()

    def solve_started(self) -> _Solve:
        """A plan went to the worker: from now until it lands the vehicle's time runs no faster than wall time."""
        solve = _Solve(self.now_s(), time.monotonic())
        self._solves.append(solve)
        self._send_ack()
        return solve

    async def solve_finished(self, solve: _Solve, wall_s: float | None) -> None:
        """Return at the vehicle time the plan lands: its submission time plus its measured solve time."""
        solve.wall_s = time.monotonic() - solve.wall0_s if wall_s is None else float(wall_s)
        self._send_ack()
        try:
            await self.sleep_until(solve.t_s + solve.wall_s)
        finally:
            with contextlib.suppress(ValueError):
                self._solves.remove(solve)
            self._send_ack()

    def hold_s(self) -> float | None:
        """The service time the simulator may not pass yet (a solve in progress or landing), or None."""
        if not self._solves:
            return None
        wall = time.monotonic()
        return min(s.t_s + (s.wall_s if s.wall_s is not None else wall - s.wall0_s) for s in self._solves)

    async def close(self) -> None:
        """Tell the simulator to stop waiting for us (it paces itself from then on)."""
        self._send_ack(leaving=True)
        self._left = True  # (a tick still queued must not say hello again)
        await asyncio.sleep(0)

    # internals
    def next_due_s(self) -> float:
        while self._sleepers and self._sleepers[0][2].done():
            heapq.heappop(self._sleepers)
        return self._sleepers[0][0] if self._sleepers else math.inf

    def _send_ack(self, *, leaving: bool = False) -> None:
        if self._transport is None or self._left:
            return
        now = self.now_s()
        hold = None if leaving else self.hold_s()
        self._reported_next_s = self.next_due_s()
        self._transport.send_raw(
            encode_ack(
                self._mav,
                self._t_us,
                next_in_s=self._reported_next_s - now,
                hold_in_s=None if hold is None else hold - now,
                leaving=leaving,
            )
        )
        if hold is not None and self._poke_handle is None and any(s.wall_s is None for s in self._solves):
            # a solve is running: its hold moves with wall time, so tell the simulator again shortly
            def again() -> None:
                self._poke_handle = None
                self._send_ack()

            self._poke_handle = asyncio.get_running_loop().call_later(_SOLVE_POKE_WALL_S, again)

    async def _on_tick(self, t_us: int, deliver: Callable[[], None]) -> None:
        if t_us < self._t_us:  # an old tick (re-sent, or reordered): say again where we are
            self._send_ack()
            return
        self.ticks += 1
        self._t_us = t_us
        self._in_tick = True
        try:
            deliver()  # the frames of the step this tick ends, stamped with its time
            while self._sleepers and self._due(self._sleepers[0][0]):
                _, _, fut = heapq.heappop(self._sleepers)
                if not fut.done():
                    fut.set_result(None)
            for _ in range(self._yields):  # let the woken timers run up to their next sleep
                await asyncio.sleep(0)
        finally:
            self._in_tick = False
        self._send_ack()


class _LockstepTransport:
    """A transport wrapper: ticks out, other bytes buffered until their step's tick (or a wall fallback)."""

    def __init__(self, inner: Any, clock: LockstepFollower) -> None:
        self.inner = inner
        self.clock = clock
        self._on_bytes: Callable[..., None] = lambda data, *peer: None
        self._queue: asyncio.Queue[tuple[int, bytes, tuple[Any, ...]]] = asyncio.Queue()
        self._pump: asyncio.Task[None] | None = None
        self._simulator: Any = None  # (udpin: the address of the first tick)

    def __getattr__(self, name: str) -> Any:  # peer, local_port, peers, send_errors ... of the real transport
        return getattr(self.inner, name)

    async def start(self, on_bytes: Callable[..., None], **kwargs: Any) -> None:
        self._on_bytes = on_bytes
        await self.inner.start(self._received, **kwargs)  # (peer_aware: the callback also gets the peer)
        self._pump = asyncio.create_task(self._run(), name="companion-lockstep")
        # no hello here: the first timer that goes to sleep sends the first ack, which is the hello (so the
        # simulator never steps past a timer it has not been told about)

    def _received(self, data: bytes, *peer: Any) -> None:
        lockstep = lockstep_msgid(data) is not None
        if lockstep and not self._from_simulator(peer):
            # a tick from anyone else is an ordinary frame (the peer table, the guard and the codec deal with
            # it): found by ``companion fuzz``, a HIL_SENSOR from any port moved the vehicle clock to its time
            lockstep = False
            self.clock.foreign_ticks += 1
        self._queue.put_nowait((1 if lockstep else 0, data, peer))

    def _from_simulator(self, peer: tuple[Any, ...]) -> bool:
        """Whether ``peer`` is the simulator: the endpoint the link sends to (``udpout``), else the first that
        sent a tick; a transport that names no peer (serial, memory) has only the one."""
        if not peer:
            return True
        fixed = getattr(self.inner, "fixed", None)
        if fixed is not None:
            return bool(peer[0] == fixed)
        if self._simulator is None:
            self._simulator = peer[0]
        return bool(peer[0] == self._simulator)

    async def _run(self) -> None:
        buffered: list[tuple[bytes, tuple[Any, ...]]] = []
        loop = asyncio.get_running_loop()

        def deliver() -> None:
            for data, peer in buffered:
                try:
                    self._on_bytes(data, *peer)
                except Exception:  # the shell's handler must not stop the clock
                    log.exception("frame handler failed")
            buffered.clear()

        seq = 0
        while True:
            kind, data, peer = await self._queue.get()
            if kind == 0:
                if not buffered:  # no tick for a while (the simulator stopped): do not sit on a GCS's frames
                    seq += 1
                    loop.call_later(self.clock._fallback_wall_s, self._queue.put_nowait, (2, seq.to_bytes(8), ()))
                buffered.append((data, peer))
                continue
            if kind == 2:
                if int.from_bytes(data) == seq:
                    deliver()
                continue
            msg = decode_lockstep(data)
            if msg is None or msg.get_msgId() != TICK_MSG_ID:
                self.clock.bad_ticks += int(msg is None)
                continue
            seq += 1  # (a pending fallback is void)
            await self.clock._on_tick(int(msg.time_usec), deliver)

    def send(self, data: bytes) -> None:
        self.inner.send(data)

    def send_raw(self, data: bytes) -> None:
        self.inner.send(data)

    async def close(self) -> None:
        if self._pump is not None:
            self._pump.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._pump
            self._pump = None
        await self.inner.close()
