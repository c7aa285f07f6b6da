"""The executor interface (pure): how a plan becomes what an autopilot is sent, one module per autopilot.

An executor is a small object with no I/O and no mutable state of its own. Every setpoint tick the core calls
``step(inp, state)`` with an :class:`ExecInput` (the time-indexed schedule that holds the plan and the circle,
the vehicle's state, ``now_s``, the link's ids) and the state the executor returned last time (``None`` after a
new plan), and gets an :class:`ExecStep` back:

- ``commands``: the link commands to send now (a setpoint, a heading command, or nothing this tick);
- ``reference``: the point of the plan the commands aim at, a full position + velocity + acceleration
  :class:`~companion.service._schedule.Setpoint` that the core checks (finite, fence, limits) before anything
  is sent, and that the divergence failsafe and the metrics compare the vehicle with;
- ``progress``: arc length done along the transfer, cross-track error, on the circle, arrived;
- ``state``: the executor's own frozen state for the next tick.

``mode_command`` and ``release`` say how this autopilot is taken and handed back: ``mode_command`` returns the
commands that ask for (or leave) the streaming mode, or ``None`` for the core's default (PX4 OFFBOARD /
AUTO.LOITER, ArduCopter GUIDED / LOITER); ``release`` returns what must be sent whenever the companion stops
streaming for any reason (ArduPlane: clear its heading mode, which has no timeout of its own).

Time-indexed (multicopter), path-indexed (PX4 fixed-wing) and heading-command (ArduPlane) executors live in
:mod:`._time`, :mod:`._px4_fw` and :mod:`._arduplane`; a new autopilot is a new module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

from companion.service._events import OutCommand, SendCommand, SendCommandInt
from companion.service._schedule import ArcSegment, CircleHold, PlanSegment, Schedule, Setpoint
from companion.service._vehicle import VehicleState

__all__ = ["ExecInput", "ExecStep", "Executor", "LinkTarget", "Progress", "plan_parts"]


@dataclass(frozen=True, slots=True)
class LinkTarget:
    """Who the commands go to, and the vehicle's clock for their time stamps."""

    system_id: int
    component_id: int
    time_boot_ms: int


@dataclass(frozen=True, slots=True)
class ExecInput:
    """One tick's input. ``active``: the autopilot's HEARTBEAT shows our mode (commands that need it may go)."""

    now_s: float
    schedule: Schedule
    vehicle: VehicleState
    link: LinkTarget
    active: bool = False
    arrival_tolerance_m: float = 10.0


@dataclass(frozen=True, slots=True)
class Progress:
    """Where the vehicle is along the plan. ``arc_m`` of ``length_m`` along the transfer (m); ``cross_track_m``
    signed, > 0 right of the path; ``on_circle``: following the target circle; ``arrived``: on it within the
    arrival tolerance (path executors) or the plan's clock ran out (time executor)."""

    arc_m: float
    length_m: float
    cross_track_m: float
    on_circle: bool
    arrived: bool


@dataclass(frozen=True, slots=True)
class ExecStep:
    commands: tuple[OutCommand, ...]
    reference: Setpoint
    progress: Progress
    state: Any


class Executor(Protocol):
    @property
    def name(self) -> str: ...

    def step(self, inp: ExecInput, state: Any) -> ExecStep: ...

    def mode_command(self, inp: ExecInput, *, offboard: bool) -> SendCommand | SendCommandInt | None: ...

    def release(self, inp: ExecInput) -> tuple[OutCommand, ...]: ...


def plan_parts(schedule: Schedule, now_s: float) -> tuple[PlanSegment | None, CircleHold | None]:
    """The transfer being flown at ``now_s`` (the last plan segment that has started) and the circle after it.

    Both are None before the first plan takes effect (the vehicle then flies itself: the predicted arc).
    """
    seg: PlanSegment | None = None
    hold: CircleHold | None = None
    for start, s in zip(schedule.starts_s, schedule.segments, strict=True):
        if start > now_s:
            break
        if isinstance(s, PlanSegment):
            seg, hold = s, None
        elif isinstance(s, CircleHold) and seg is not None:
            hold = s
    if seg is not None and hold is None:
        i = schedule.segments.index(seg)
        nxt = schedule.segments[i + 1] if i + 1 < len(schedule.segments) else None
        hold = nxt if isinstance(nxt, CircleHold) else None
    return seg, hold


def arc_reference(schedule: Schedule, now_s: float) -> tuple[Setpoint, bool]:
    """The time-indexed setpoint at ``now_s``, and whether it is the vehicle's own predicted arc."""
    if schedule.empty:
        raise ValueError("empty schedule")
    return schedule.setpoint_at(now_s), isinstance(schedule.segment_at(now_s), ArcSegment)


NO_PROGRESS = Progress(0.0, math.nan, math.nan, False, False)
