"""The control state machine: who flies the vehicle. Everything that changes it lives in this file.

States::

    IDLE      not streaming; the autopilot flies itself. The only state we ever fall back to.
    PLANNING  a request was accepted; a plan is being computed. Still not streaming.
    STARTING  plan in hand; streaming setpoints; the offboard/guided mode was (or will be) requested.
    ACTIVE    the autopilot's HEARTBEAT shows our mode; we stream the plan, then hold the circle; replans splice.

Events and the table (anything not in the table is illegal and raises :class:`TransitionError`)::

    IDLE      REQUEST -> PLANNING
    PLANNING  REQUEST -> PLANNING      PLAN_READY -> STARTING   PLAN_FAILED -> IDLE
              STOP, LINK_LOST, NOT_FLYING -> IDLE
    STARTING  REQUEST -> PLANNING      MODE_CONFIRMED -> ACTIVE MODE_TIMEOUT -> IDLE
              MODE_LOST, STOP, LINK_LOST, NOT_FLYING, UNSAFE -> IDLE
    ACTIVE    REQUEST -> ACTIVE        PLAN_READY -> ACTIVE     PLAN_FAILED -> ACTIVE (keep holding)
              MODE_LOST, STOP, LINK_LOST, NOT_FLYING, UNSAFE, DIVERGED -> IDLE

``MODE_LOST`` is the pilot (or a GCS, or a failsafe) taking the vehicle: the HEARTBEAT shows another mode, or
the autopilot acknowledges someone else's mode-changing command. We go IDLE and never take it back without a
new REQUEST. ``DIVERGED`` is the divergence failsafe: the vehicle stayed further from the streamed path
(cross-track) or altitude than ``[failsafe]`` allows for ``divergence_time_s`` while we were in control; we ask
the autopilot to hold and go IDLE (only from ACTIVE: before the autopilot shows our mode it flies itself, and
its distance to our path means nothing). The table is data so that a test can walk every entry and every illegal pair.
"""

from __future__ import annotations

from enum import Enum

from companion.errors import CompanionError

__all__ = ["TRANSITIONS", "ControlEvent", "ControlState", "TransitionError", "next_state"]


class ControlState(Enum):
    IDLE = "idle"
    PLANNING = "planning"
    STARTING = "starting"
    ACTIVE = "active"


class ControlEvent(Enum):
    REQUEST = "request"
    PLAN_READY = "plan_ready"
    PLAN_FAILED = "plan_failed"
    MODE_CONFIRMED = "mode_confirmed"
    MODE_TIMEOUT = "mode_timeout"
    MODE_LOST = "mode_lost"
    STOP = "stop"
    LINK_LOST = "link_lost"
    NOT_FLYING = "not_flying"
    UNSAFE = "unsafe"
    DIVERGED = "diverged"


class TransitionError(CompanionError):
    """An event that is not allowed in the current state (a bug in the caller, never a vehicle condition)."""

    def __init__(self, state: ControlState, event: ControlEvent) -> None:
        self.state = state
        self.event = event
        super().__init__(f"event {event.name} is not allowed in state {state.name}")


S, E = ControlState, ControlEvent
TRANSITIONS: dict[tuple[ControlState, ControlEvent], ControlState] = {
    (S.IDLE, E.REQUEST): S.PLANNING,
    (S.PLANNING, E.REQUEST): S.PLANNING,
    (S.PLANNING, E.PLAN_READY): S.STARTING,
    (S.PLANNING, E.PLAN_FAILED): S.IDLE,
    (S.PLANNING, E.STOP): S.IDLE,
    (S.PLANNING, E.LINK_LOST): S.IDLE,
    (S.PLANNING, E.NOT_FLYING): S.IDLE,
    (S.STARTING, E.REQUEST): S.PLANNING,
    (S.STARTING, E.MODE_CONFIRMED): S.ACTIVE,
    (S.STARTING, E.MODE_TIMEOUT): S.IDLE,
    (S.STARTING, E.MODE_LOST): S.IDLE,
    (S.STARTING, E.STOP): S.IDLE,
    (S.STARTING, E.LINK_LOST): S.IDLE,
    (S.STARTING, E.NOT_FLYING): S.IDLE,
    (S.STARTING, E.UNSAFE): S.IDLE,
    (S.ACTIVE, E.REQUEST): S.ACTIVE,
    (S.ACTIVE, E.PLAN_READY): S.ACTIVE,
    (S.ACTIVE, E.PLAN_FAILED): S.ACTIVE,
    (S.ACTIVE, E.MODE_LOST): S.IDLE,
    (S.ACTIVE, E.STOP): S.IDLE,
    (S.ACTIVE, E.LINK_LOST): S.IDLE,
    (S.ACTIVE, E.NOT_FLYING): S.IDLE,
    (S.ACTIVE, E.UNSAFE): S.IDLE,
    (S.ACTIVE, E.DIVERGED): S.IDLE,
}
del S, E

#: States in which setpoints are streamed.
STREAMING_STATES = frozenset({ControlState.STARTING, ControlState.ACTIVE})


def next_state(state: ControlState, event: ControlEvent) -> ControlState:
    """The state after ``event``; raises :class:`TransitionError` if the table has no entry."""
    try:
        return TRANSITIONS[(state, event)]
    except KeyError:
        raise TransitionError(state, event) from None


def allowed(state: ControlState, event: ControlEvent) -> bool:
    return (state, event) in TRANSITIONS
