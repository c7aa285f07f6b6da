"""Every row of the simulator's mode/arming transition tables, and every way a row can be refused."""

from __future__ import annotations

import pytest

from companion.modes import custom_mode
from sitl_bridge._transitions import (
    BOOT_MODE,
    TABLES,
    Conditions,
    Event,
    FlightState,
    TransitionDenied,
    initial_state,
    selectable_modes,
    transition,
)


def _modes(key):
    rows = TABLES[key]
    modes = {BOOT_MODE[key]} | {r.from_mode for r in rows if r.from_mode != "*"}
    modes |= {r.to_mode for r in rows if r.to_mode is not None}
    return sorted(modes)


def _satisfying(requires):
    """A state and conditions under which every requirement of a row holds."""
    armed = "disarmed" not in requires and ("armed" in requires or False)
    landed = "in_air" not in requires
    return armed, Conditions(landed=landed, setpoints_ready=True, prearm_ok=True)


CASES = []
for key, rows in TABLES.items():
    for row in rows:
        froms = _modes(key) if row.from_mode == "*" else [row.from_mode]
        for mode in froms:
            CASES.append(pytest.param(key, row, mode, id=f"{key[0]}-{key[1]}-{mode}-{row.event}"))


@pytest.mark.parametrize(("key", "row", "mode"), CASES)
def test_every_row_fires_when_its_requirements_hold(key, row, mode):
    flavor, vehicle = key
    armed, cond = _satisfying(row.requires)
    if row.event == Event.DISARM:
        armed = True
    state = FlightState(mode=mode, armed=armed)
    event, target = (row.event if isinstance(row.event, tuple) else (row.event, None))
    # an exact row for this mode wins over a "*" row: expect whichever the table says applies
    exact = next((r for r in rows if r.from_mode == mode and r.event == row.event), None)
    applied = exact or row
    new = transition(flavor, vehicle, state, event, cond, target=target)
    assert new.mode == (applied.to_mode or mode)
    assert new.armed == (applied.armed_after if applied.armed_after is not None else armed)
    # every mode a row can reach has a HEARTBEAT custom_mode
    custom_mode(flavor, vehicle, new.mode)


REQ_CASES = []
for key, rows in TABLES.items():
    for row in rows:
        for req in row.requires:
            REQ_CASES.append(pytest.param(key, row, req, id=f"{key[0]}-{key[1]}-{row.event}-{req}"))


@pytest.mark.parametrize(("key", "row", "req"), REQ_CASES)
def test_each_requirement_is_enforced(key, row, req):
    flavor, vehicle = key
    armed, cond = _satisfying(row.requires)
    broken = {
        "armed": dict(armed=False),
        "disarmed": dict(armed=True),
        "landed": dict(landed=False),
        "in_air": dict(landed=True),
        "setpoints_ready": dict(setpoints_ready=False),
        "prearm_ok": dict(prearm_ok=False),
    }[req]
    if "armed" in broken:
        armed = broken.pop("armed")
    cond = Conditions(**{**{"landed": cond.landed, "setpoints_ready": True, "prearm_ok": True}, **broken})
    mode = row.from_mode if row.from_mode != "*" else BOOT_MODE[key]
    event, target = (row.event if isinstance(row.event, tuple) else (row.event, None))
    with pytest.raises(TransitionDenied) as info:
        transition(flavor, vehicle, FlightState(mode=mode, armed=armed), event, cond, target=target)
    assert info.value.reason


@pytest.mark.parametrize("key", list(TABLES), ids=lambda k: f"{k[0]}-{k[1]}")
def test_events_without_a_row_are_denied(key):
    flavor, vehicle = key
    cond = Conditions(landed=False, setpoints_ready=True)
    for mode in _modes(key):
        for event in Event:
            if event is Event.SET_MODE:
                continue
            has_row = any(r.event == event and r.from_mode in (mode, "*") for r in TABLES[key])
            state = FlightState(mode=mode, armed=True)
            if not has_row:
                with pytest.raises(TransitionDenied):
                    transition(flavor, vehicle, state, event, cond)
        with pytest.raises(TransitionDenied, match="not available"):
            transition(flavor, vehicle, FlightState(mode=mode), Event.SET_MODE, cond, target="NO_SUCH_MODE")


def test_flavour_specific_rules():
    air = Conditions(landed=False, setpoints_ready=False)
    # PX4: OFFBOARD needs a setpoint stream
    with pytest.raises(TransitionDenied, match="setpoints"):
        transition("px4", "plane", FlightState("AUTO.LOITER", True), Event.SET_MODE, air, target="OFFBOARD")
    # ArduPlane: takeoff is a mode; NAV_TAKEOFF is refused with a hint
    with pytest.raises(TransitionDenied, match="TAKEOFF mode"):
        transition("ardupilot", "plane", FlightState("MANUAL", True), Event.TAKEOFF, Conditions(landed=True))
    # ArduCopter: takeoff only in GUIDED
    with pytest.raises(TransitionDenied, match="GUIDED"):
        transition("ardupilot", "copter", FlightState("LOITER", True), Event.TAKEOFF, Conditions(landed=True))
    # ArduPilot has no offboard-loss transition: GUID_TIMEOUT does not change the mode
    with pytest.raises(TransitionDenied):
        transition("ardupilot", "copter", FlightState("GUIDED", True), Event.SETPOINT_LOSS, air)
    assert initial_state("px4", "copter") == FlightState("AUTO.LOITER", False)
    assert "OFFBOARD" in selectable_modes("px4", "plane")
    assert "GUIDED" in selectable_modes("ardupilot", "plane")
    assert "OFFBOARD" not in selectable_modes("ardupilot", "copter")
