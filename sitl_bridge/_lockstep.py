"""The simulator as lockstep time master: time moves only when every follower has caught up.

The protocol (ticks HIL_SENSOR, acks HIL_ACTUATOR_CONTROLS, as PX4's SITL lockstep uses them) and why it looks
as it does are in :mod:`companion.service._clock`, the follower's side. The wire format is here (both sides use
it); so is the master's side:

- A follower is whoever sends an ack with the lockstep flag, keyed by its MAVLink (system, component) and
  answered at the address it spoke from. Its first ack is its hello.
- Each step: the simulator's shell calls ``sleep_until(t)``. If the current step's tick has not gone out, it
  goes now (after the step's frames, which the shell flushed just before). Then the clock waits for every
  follower's ack of that tick (re-sending the tick every ``resend_wall_s`` to a follower that is silent: a
  datagram can be lost when a busy host's socket buffer overflows, as ArduPilot's SITL re-sends its servo frame),
  and advances to the earliest of ``t``, every follower's next timer and every follower's hold. It may stop at a
  follower's time that is not ``t`` (a tick with no physics); a hold it has reached blocks until a fresh ack
  moves it.
- No follower yet: time does not move (PX4's simulator waits for PX4 to connect the same way). Once the last
  follower has left (an ack with the leaving flag), time runs at ``pace`` x wall time, as :class:`ScaledClock`.

:class:`LockstepState` is the pure bookkeeping (no clock, no socket); :class:`LockstepClock` the asyncio shell
the simulator's ``_run`` loop awaits.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from companion.errors import ConfigError

__all__ = [
    "ACK_MSG_ID",
    "FLAG_LEAVING",
    "FLAG_LOCKSTEP",
    "TICK_MSG_ID",
    "LockstepClock",
    "LockstepState",
    "decode_lockstep",
    "encode_ack",
    "encode_tick",
    "lockstep_msgid",
]

TICK_MSG_ID = mavlink.MAVLINK_MSG_ID_HIL_SENSOR  # 107
ACK_MSG_ID = mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS  # 93
#: As PX4 sets it in its HIL_ACTUATOR_CONTROLS (``SimulatorMavlink::actuator_controls_from_outputs``,
#: ``src/modules/simulation/simulator_mavlink/SimulatorMavlink.cpp:139-141`` @002cb24: ``#if
#: defined(ENABLE_LOCKSTEP_SCHEDULER)`` ``msg->flags |= 1;``, with ``time_usec`` = PX4's clock at ``:125``).
FLAG_LOCKSTEP = 1
FLAG_LEAVING = 2  # ours: the follower stops following (shutdown); the simulator no longer waits for it
#: The simulator's lockstep ticks come from this component (MAV_COMP_ID_SYSTEM_CONTROL would do as well; PX4's
#: simulator link has no component of its own).
LOCKSTEP_COMPONENT = 1
#: A tick or ack says at most this far ahead (float32 seconds stay exact to the microsecond below 16 s).
MAX_AHEAD_S = 10.0
_LOCKSTEP_IDS = (TICK_MSG_ID, ACK_MSG_ID)


# ---------------------------------------------------------------- wire format (pure)


def lockstep_msgid(data: bytes) -> int | None:
    """The message id if ``data`` is one whole MAVLink frame of a lockstep message (tick or ack), else None.

    Only the header is read (v2 0xFD: id at bytes 7-9; v1 0xFE: byte 5); :func:`decode_lockstep` checks the CRC.
    """
    if len(data) >= 12 and data[0] == 0xFD:
        msgid = data[7] | (data[8] << 8) | (data[9] << 16)
        length = 12 + data[1] + (13 if data[2] & 1 else 0)
    elif len(data) >= 8 and data[0] == 0xFE:
        msgid, length = data[5], 8 + data[1]
    else:
        return None
    return msgid if msgid in _LOCKSTEP_IDS and len(data) == length else None


def encode_tick(mav: mavlink.MAVLink, t_us: int) -> bytes:
    """HIL_SENSOR with ``time_usec`` = simulation time (sensor fields zero, ``fields_updated`` 0, id 0)."""
    msg = mavlink.MAVLink_hil_sensor_message(t_us, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    return bytes(msg.pack(mav))


def encode_ack(
    mav: mavlink.MAVLink, t_us: int, *, next_in_s: float, hold_in_s: float | None, leaving: bool = False
) -> bytes:
    """HIL_ACTUATOR_CONTROLS: caught up to ``t_us``; next timer in ``next_in_s``; may run ``hold_in_s`` ahead."""
    controls = [0.0] * 16
    controls[0] = min(max(next_in_s, 0.0), MAX_AHEAD_S)
    controls[1] = math.nan if hold_in_s is None else min(max(hold_in_s, 0.0), MAX_AHEAD_S)
    flags = FLAG_LOCKSTEP | (FLAG_LEAVING if leaving else 0)
    msg = mavlink.MAVLink_hil_actuator_controls_message(t_us, controls, 0, flags)
    return bytes(msg.pack(mav))


def decode_lockstep(data: bytes) -> Any | None:
    """The pymavlink message of a lockstep frame with a good CRC, else None (never raises)."""
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    try:
        msgs = parser.parse_buffer(data) or []
    except Exception:  # hostile bytes: a frame that does not decode is not a tick
        return None
    for m in msgs:
        if m.get_msgId() in _LOCKSTEP_IDS:
            return m
    return None


SendTo = Callable[[Any, bytes], None]


@dataclass(slots=True)
class _Follower:
    token: Any  # where to send its ticks (the shell's (socket, address))
    acked_us: int
    next_us: int
    hold_us: int | None


class LockstepState:
    """Followers and what each has acknowledged. Times are integer microseconds of simulation time."""

    def __init__(self) -> None:
        self.followers: dict[tuple[int, int], _Follower] = {}
        self.ever_followed = False

    def on_ack(
        self, key: tuple[int, int], token: Any, now_us: int, t_us: int, next_in_s: float, hold_in_s: float, flags: int
    ) -> bool:
        """Record one ack; True if it changed something the master waits on."""
        if not flags & FLAG_LOCKSTEP:
            return False
        if flags & FLAG_LEAVING:
            return self.followers.pop(key, None) is not None
        f = self.followers.get(key)
        if f is None:  # hello: it has caught up with whatever time it is
            self.ever_followed = True
            f = self.followers[key] = _Follower(token, now_us, now_us, None)
            t_us = now_us
        f.token = token
        if t_us < f.acked_us or t_us > now_us:  # old (re-sent tick) or impossible: ignore
            return False
        f.acked_us = t_us
        nxt = next_in_s if math.isfinite(next_in_s) and next_in_s >= 0 else 10.0
        f.next_us = t_us + max(0, round(nxt * 1e6))
        f.hold_us = t_us + max(0, round(hold_in_s * 1e6)) if math.isfinite(hold_in_s) else None
        return True

    def lagging(self, now_us: int) -> list[_Follower]:
        return [f for f in self.followers.values() if f.acked_us < now_us]

    def limit_us(self, target_us: int) -> int:
        """How far time may go towards ``target_us`` (never past a follower's next timer or hold)."""
        lim = target_us
        for f in self.followers.values():
            lim = min(lim, f.next_us)
            if f.hold_us is not None:
                lim = min(lim, f.hold_us)
        return lim


class LockstepClock:
    """The simulator's clock in lockstep (``sitl-bridge sim --lockstep``); ``pace`` applies with no follower."""

    lockstep = True

    def __init__(self, pace: float = 1.0, *, system_id: int = 1, resend_wall_s: float = 0.2) -> None:
        if not (isinstance(pace, int | float) and math.isfinite(pace) and 0.0 < pace <= 1000.0):
            raise ConfigError("speedup", f"must be a number in (0, 1000], got {pace!r}")
        self.pace = float(pace)
        self.state = LockstepState()
        self.now_us = 0
        self._now_s = 0.0  # the exact float the shell asked for when time stopped at its own target
        self.ticks_sent = 0
        self.resends = 0
        self._ticked = True  # time 0 needs no tick: nothing has been flushed yet
        self._waiter: asyncio.Future[bool] | None = None
        self._mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=LOCKSTEP_COMPONENT)
        self._resend_wall_s = resend_wall_s
        self.send_to: SendTo = lambda token, data: None

    def now_s(self) -> float:
        return self._now_s

    # ------------------------------------------------------------------ from the shell's sockets
    def intercept(self, data: bytes, token: Any) -> bool:
        """True if ``data`` was a lockstep frame (taken out of the stream); records acks."""
        msgid = lockstep_msgid(data)
        if msgid is None:
            return False
        msg = decode_lockstep(data)
        if msg is None or msgid != ACK_MSG_ID:
            return True  # a tick echoed back, or a bad lockstep frame: never the autopilot's business
        controls = list(msg.controls)
        changed = self.state.on_ack(
            (msg.get_srcSystem(), msg.get_srcComponent()),
            token,
            self.now_us,
            int(msg.time_usec),
            float(controls[0]),
            float(controls[1]),
            int(msg.flags),
        )
        if changed and self._waiter is not None and not self._waiter.done():
            self._waiter.set_result(True)
        return True

    # ------------------------------------------------------------------ the Clock protocol
    async def sleep_until(self, t_s: float) -> None:
        target_us = math.ceil(t_s * 1e6 - 1e-3)
        while True:
            if not self.state.followers:
                if target_us <= self.now_us:  # (within a microsecond: the shell's float wins)
                    self._now_s = max(self._now_s, t_s)
                    await asyncio.sleep(0)
                    return
                if not self.state.ever_followed:  # wait for the first follower, time frozen
                    await self._wait_changed(None)
                    continue
                await asyncio.sleep((target_us - self.now_us) * 1e-6 / self.pace)  # everyone left: paced
                self.now_us = max(self.now_us, target_us)
                self._now_s = max(self._now_s, t_s)
                return
            if not self._ticked:
                self._tick(list(self.state.followers.values()))
            while self.state.lagging(self.now_us):
                if not await self._wait_changed(self._resend_wall_s):
                    self.resends += 1
                    self._tick(self.state.lagging(self.now_us))
                if not self.state.followers:
                    break
            if not self.state.followers:
                continue
            lim = self.state.limit_us(target_us)
            if lim <= self.now_us:
                if target_us <= self.now_us:  # (within a microsecond: the shell's float wins)
                    self._now_s = max(self._now_s, t_s)
                    await asyncio.sleep(0)
                    return
                await self._wait_changed(None)  # held (a plan is pending): a fresh ack will move the hold
                continue
            self.now_us = lim
            self._now_s = t_s if lim >= target_us else lim * 1e-6
            self._ticked = False
            if lim >= target_us:
                return

    def _tick(self, followers: list[Any]) -> None:
        frame = encode_tick(self._mav, self.now_us)
        for f in followers:
            self.send_to(f.token, frame)
        self.ticks_sent += 1
        self._ticked = True

    async def _wait_changed(self, timeout_s: float | None) -> bool:
        """Until an ack changes something (True) or ``timeout_s`` of wall time passes (False).

        A plain future and a timer, not ``asyncio.wait_for``: on Python 3.11 that can swallow a cancellation
        that arrives as the event is set, and the simulator's task would then never stop."""
        loop = asyncio.get_running_loop()
        fut: asyncio.Future[bool] = loop.create_future()
        self._waiter = fut

        def expire() -> None:
            if not fut.done():
                fut.set_result(False)

        handle = None if timeout_s is None else loop.call_later(timeout_s, expire)
        try:
            return await fut
        finally:
            self._waiter = None
            if handle is not None:
                handle.cancel()
