"""Flight-mode and arming state machine of the simulated autopilot: everything that changes the mode lives here.

The state is a :class:`FlightState` (mode name + armed flag). Events are :class:`Event` values; a mode request is
``Event.SET_MODE`` with the target mode name. Each flavour/vehicle pair has one explicit table of rows
``(from_mode, event, to_mode, armed_after, requires)``:

- ``from_mode`` is a mode name or ``"*"`` (any mode of that table);
- ``event`` is an :class:`Event`, or ``(Event.SET_MODE, target)`` for a mode request;
- ``to_mode`` is the new mode, or ``None`` to keep the mode; ``armed_after`` the new armed flag or ``None``;
- ``requires`` names conditions that must hold: ``armed``, ``disarmed``, ``landed``, ``in_air``,
  ``setpoints_ready`` (PX4: an offboard setpoint younger than ``COM_OF_LOSS_T``; one is enough, there is no
  minimum stream time: ``src/modules/commander/HealthAndArmingChecks/checks/offboardCheck.cpp:46-66`` @0254017)
  and ``prearm_ok``.

:func:`transition` looks up the row (exact mode first, then ``"*"``) and raises :class:`TransitionDenied`,
carrying a one-line reason a STATUSTEXT can show, when there is none or a requirement fails. What the vehicle does
in a mode (hold, loiter, track setpoints) is not decided here but in :mod:`sitl_bridge.vehicle`.

Real-autopilot behaviour copied here (see ENVIRONMENT.md): PX4 enters OFFBOARD only while a fresh setpoint is in
(``offboardCheck.cpp:46-66``, above) and falls back to AUTO.LOITER when they stop (``SETPOINT_LOSS``); ArduCopter
takes off only in GUIDED, armed and on the ground; ArduPlane treats take-off as a mode (TAKEOFF) and refuses
MAV_CMD_NAV_TAKEOFF and NAV_LAND; ArduPilot's GUIDED timeout does not change the mode (the vehicle stops instead),
so it has no row here.
"""

from __future__ import annotations

from dataclasses import dataclass

try:
    from enum import StrEnum
except ImportError:  # Python 3.10
    from enum import Enum

    class StrEnum(str, Enum):  # type: ignore[no-redef]
        def __str__(self) -> str:
            return str(self.value)


from companion.modes import Flavor, VehicleKind

__all__ = [
    "BOOT_MODE",
    "TABLES",
    "Conditions",
    "Event",
    "FlightState",
    "Row",
    "TransitionDenied",
    "initial_state",
    "selectable_modes",
    "transition",
]


class TransitionDenied(Exception):
    """The event is not allowed in this state; ``reason`` is a short human-readable line.

    Not part of the product's error tree (:mod:`companion.errors`): the simulated autopilot turns it into a
    COMMAND_ACK DENIED and a STATUSTEXT and never lets it out.
    """

    def __init__(self, reason: str) -> None:
        self.reason = reason
        super().__init__(reason)


class Event(StrEnum):
    SET_MODE = "set_mode"
    ARM = "arm"
    DISARM = "disarm"
    TAKEOFF = "takeoff"  # MAV_CMD_NAV_TAKEOFF
    TAKEOFF_DONE = "takeoff_done"  # physics: take-off altitude reached
    LAND = "land"  # MAV_CMD_NAV_LAND
    LANDED = "landed"  # physics: touched down while landing
    ORBIT = "orbit"  # MAV_CMD_DO_ORBIT
    REPOSITION = "reposition"  # MAV_CMD_DO_REPOSITION
    SETPOINT_LOSS = "setpoint_loss"  # PX4: no setpoint for COM_OF_LOSS_T while in OFFBOARD


@dataclass(frozen=True, slots=True)
class FlightState:
    mode: str
    armed: bool = False


@dataclass(frozen=True, slots=True, kw_only=True)
class Conditions:
    """Facts the guards read, taken from the vehicle and the setpoint stream at the time of the event."""

    landed: bool
    setpoints_ready: bool = False
    prearm_ok: bool = True


EventKey = Event | tuple[Event, str]


@dataclass(frozen=True, slots=True)
class Row:
    from_mode: str
    event: EventKey
    to_mode: str | None
    armed_after: bool | None = None
    requires: tuple[str, ...] = ()


def _set(target: str, *, requires: tuple[str, ...] = ()) -> Row:
    return Row("*", (Event.SET_MODE, target), target, None, requires)


_ARMING = (
    Row("*", Event.ARM, None, True, ("disarmed", "landed", "prearm_ok")),
    Row("*", Event.DISARM, None, False, ("armed", "landed")),
)

_PX4 = (
    *_ARMING,
    _set("AUTO.LOITER"),
    _set("OFFBOARD", requires=("setpoints_ready",)),
    _set("AUTO.TAKEOFF", requires=("armed",)),
    _set("AUTO.LAND", requires=("in_air",)),
    Row("*", Event.TAKEOFF, "AUTO.TAKEOFF", None, ("armed",)),
    Row("AUTO.TAKEOFF", Event.TAKEOFF_DONE, "AUTO.LOITER"),
    Row("*", Event.LAND, "AUTO.LAND", None, ("in_air",)),
    Row("AUTO.LAND", Event.LANDED, None, False),
    Row("*", Event.ORBIT, "POSCTL.ORBIT", None, ("in_air",)),
    Row("OFFBOARD", Event.SETPOINT_LOSS, "AUTO.LOITER"),
)

_ARDUCOPTER = (
    *_ARMING,
    *(_set(m) for m in ("STABILIZE", "ALT_HOLD", "GUIDED", "LOITER", "LAND", "BRAKE")),
    Row("GUIDED", Event.TAKEOFF, "GUIDED", None, ("armed", "landed")),
    Row("*", Event.LAND, "LAND"),
    Row("LAND", Event.LANDED, None, False),
    Row("*", Event.REPOSITION, "GUIDED", None, ("in_air",)),
)

_ARDUPLANE = (
    *_ARMING,
    *(_set(m) for m in ("MANUAL", "FBWA", "CIRCLE", "LOITER", "GUIDED", "TAKEOFF")),
    Row("TAKEOFF", Event.TAKEOFF_DONE, "LOITER"),
    Row("*", Event.REPOSITION, "GUIDED", None, ("in_air",)),
)

#: The explicit transition tables, per (flavour, vehicle).
TABLES: dict[tuple[Flavor, VehicleKind], tuple[Row, ...]] = {
    ("px4", "copter"): _PX4,
    ("px4", "plane"): _PX4,
    ("ardupilot", "copter"): _ARDUCOPTER,
    ("ardupilot", "plane"): _ARDUPLANE,
}

#: The mode each autopilot boots in (PX4 with no RC holds; ArduCopter STABILIZE; ArduPlane MANUAL).
BOOT_MODE: dict[tuple[Flavor, VehicleKind], str] = {
    ("px4", "copter"): "AUTO.LOITER",
    ("px4", "plane"): "AUTO.LOITER",
    ("ardupilot", "copter"): "STABILIZE",
    ("ardupilot", "plane"): "MANUAL",
}

_HINTS: dict[tuple[Flavor, VehicleKind, Event], str] = {
    ("ardupilot", "plane", Event.TAKEOFF): "ArduPlane: MAV_CMD_NAV_TAKEOFF is for quadplanes; select TAKEOFF mode",
    ("ardupilot", "plane", Event.LAND): "ArduPlane: NAV_LAND needs a mission; not supported",
    ("ardupilot", "copter", Event.TAKEOFF): "takeoff needs GUIDED mode",
    ("ardupilot", "copter", Event.ORBIT): "DO_ORBIT not supported by this autopilot",
    ("ardupilot", "plane", Event.ORBIT): "DO_ORBIT not supported by this autopilot; use DO_REPOSITION",
    ("px4", "copter", Event.REPOSITION): "DO_REPOSITION not supported by this simulator",
    ("px4", "plane", Event.REPOSITION): "DO_REPOSITION not supported by this simulator",
}

_REQUIREMENT_TEXT = {
    "armed": "vehicle is not armed",
    "disarmed": "vehicle is already armed",
    "landed": "vehicle is in the air",
    "in_air": "vehicle is on the ground",
    "setpoints_ready": "no offboard setpoint within COM_OF_LOSS_T (stream setpoints first)",
    "prearm_ok": "pre-arm checks failed",
}


def initial_state(flavor: Flavor, vehicle: VehicleKind) -> FlightState:
    return FlightState(mode=BOOT_MODE[(flavor, vehicle)], armed=False)


def selectable_modes(flavor: Flavor, vehicle: VehicleKind) -> frozenset[str]:
    """Modes a client can ask for with a mode request."""
    return frozenset(
        r.event[1] for r in TABLES[(flavor, vehicle)] if isinstance(r.event, tuple) and r.event[0] is Event.SET_MODE
    )


def _holds(name: str, state: FlightState, cond: Conditions) -> bool:
    return {
        "armed": state.armed,
        "disarmed": not state.armed,
        "landed": cond.landed,
        "in_air": not cond.landed,
        "setpoints_ready": cond.setpoints_ready,
        "prearm_ok": cond.prearm_ok,
    }[name]


def find_row(flavor: Flavor, vehicle: VehicleKind, mode: str, key: EventKey) -> Row | None:
    rows = TABLES[(flavor, vehicle)]
    exact = next((r for r in rows if r.from_mode == mode and r.event == key), None)
    return exact or next((r for r in rows if r.from_mode == "*" and r.event == key), None)


def transition(
    flavor: Flavor,
    vehicle: VehicleKind,
    state: FlightState,
    event: Event,
    cond: Conditions,
    *,
    target: str | None = None,
) -> FlightState:
    """The state after ``event`` (``target`` names the mode for ``Event.SET_MODE``); raises TransitionDenied."""
    key: EventKey = (event, target or "") if event is Event.SET_MODE else event
    row = find_row(flavor, vehicle, state.mode, key)
    if row is None:
        if event is Event.SET_MODE:
            raise TransitionDenied(f"mode {target} not available")
        hint = _HINTS.get((flavor, vehicle, event))
        raise TransitionDenied(hint or f"{event.value} not allowed in {state.mode}")
    for name in row.requires:
        if not _holds(name, state, cond):
            what = f"mode {target}" if event is Event.SET_MODE else event.value
            raise TransitionDenied(f"{what} denied: {_REQUIREMENT_TEXT[name]}")
    return FlightState(
        mode=row.to_mode if row.to_mode is not None else state.mode,
        armed=row.armed_after if row.armed_after is not None else state.armed,
    )
