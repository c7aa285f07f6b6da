"""The simulator's mode and arming rules, written from what PX4 and ArduPilot document, not read from TABLES.

Sources (each test names the rule it checks):

- Arming, both autopilots: a vehicle arms only on the ground with its pre-arm checks passing, and disarms (unforced)
  only on the ground (PX4 user guide, "Arming/Disarming"; ArduPilot "Arming the motors"). ArduPilot refuses to
  arm an armed vehicle or disarm a disarmed one (``libraries/AP_Arming/AP_Arming.cpp``: ``AP_Arming::arm``
  "if (armed) { //already armed return false; }", and ``disarm`` likewise).
- PX4 offboard (user guide "Offboard Mode"; commander ``offboardCheck.cpp``): OFFBOARD is entered only while
  setpoints are arriving; when they stop for ``COM_OF_LOSS_T`` the vehicle fails safe to Hold (AUTO.LOITER, no RC)
  and stays armed. Takeoff (``MAV_CMD_NAV_TAKEOFF``) needs an armed vehicle and ends in Hold; Land needs a vehicle in
  the air and disarms on touchdown (``COM_DISARM_LAND``); Orbit needs a vehicle in the air.
- ArduCopter (copter docs "Guided Mode", "Land Mode"): ``MAV_CMD_NAV_TAKEOFF`` works in GUIDED, armed, on the ground;
  LAND can be entered from any mode and disarms on touchdown; DO_REPOSITION flies to a point in GUIDED (in the
  air); the GUID_TIMEOUT does not change the mode. ArduPlane (plane docs "Takeoff Mode", "Guided Mode"):
  take-off is a mode (TAKEOFF, then LOITER), ``MAV_CMD_NAV_TAKEOFF`` is for quadplanes, DO_REPOSITION loiters
  about a point in GUIDED.
- Boot modes: PX4 with no RC holds (AUTO.LOITER); ArduCopter boots in STABILIZE, ArduPlane in MANUAL.

``tools/mutate_tables.py`` checks that these tests notice any requirement deleted or any target changed.
"""

from __future__ import annotations

import pytest

from companion.modes import custom_mode
from sitl_bridge._transitions import Conditions, Event, FlightState, TransitionDenied, initial_state, transition

GROUND = Conditions(landed=True)
AIR = Conditions(landed=False)
PX4_VEHICLES = ("copter", "plane")
ALL = (("px4", "copter"), ("px4", "plane"), ("ardupilot", "copter"), ("ardupilot", "plane"))
PX4_MODES = ("AUTO.LOITER", "OFFBOARD", "AUTO.TAKEOFF", "AUTO.LAND")
ARDUCOPTER_MODES = ("STABILIZE", "ALT_HOLD", "GUIDED", "LOITER", "LAND", "BRAKE")
ARDUPLANE_MODES = ("MANUAL", "FBWA", "CIRCLE", "LOITER", "GUIDED", "TAKEOFF")
SELECTABLE = {
    ("px4", "copter"): PX4_MODES,
    ("px4", "plane"): PX4_MODES,
    ("ardupilot", "copter"): ARDUCOPTER_MODES,
    ("ardupilot", "plane"): ARDUPLANE_MODES,
}


def after(flavor, vehicle, mode, armed, event, cond, target=None):
    return transition(flavor, vehicle, FlightState(mode, armed), event, cond, target=target)


def refused(flavor, vehicle, mode, armed, event, cond, target=None):
    with pytest.raises(TransitionDenied) as info:
        after(flavor, vehicle, mode, armed, event, cond, target)
    assert info.value.reason  # a line a STATUSTEXT can show
    return info.value.reason


def test_each_autopilot_boots_in_its_documented_mode_disarmed():
    assert initial_state("px4", "copter") == FlightState("AUTO.LOITER", False)
    assert initial_state("px4", "plane") == FlightState("AUTO.LOITER", False)
    assert initial_state("ardupilot", "copter") == FlightState("STABILIZE", False)
    assert initial_state("ardupilot", "plane") == FlightState("MANUAL", False)


@pytest.mark.parametrize(("flavor", "vehicle"), ALL)
def test_a_vehicle_arms_only_on_the_ground_with_its_checks_passing_and_keeps_its_mode(flavor, vehicle):
    for mode in SELECTABLE[(flavor, vehicle)][:3]:
        assert after(flavor, vehicle, mode, False, Event.ARM, GROUND) == FlightState(mode, True)
        assert "air" in refused(flavor, vehicle, mode, False, Event.ARM, AIR)
        assert "pre-arm" in refused(flavor, vehicle, mode, False, Event.ARM, Conditions(landed=True, prearm_ok=False))
        refused(flavor, vehicle, mode, True, Event.ARM, GROUND)  # already armed


@pytest.mark.parametrize(("flavor", "vehicle"), ALL)
def test_a_vehicle_disarms_only_on_the_ground_and_keeps_its_mode(flavor, vehicle):
    for mode in SELECTABLE[(flavor, vehicle)][:3]:
        assert after(flavor, vehicle, mode, True, Event.DISARM, GROUND) == FlightState(mode, False)
        refused(flavor, vehicle, mode, True, Event.DISARM, AIR)  # unforced disarm in flight
        refused(flavor, vehicle, mode, False, Event.DISARM, GROUND)  # already disarmed


@pytest.mark.parametrize(("flavor", "vehicle"), ALL)
def test_every_documented_mode_can_be_selected_and_selecting_one_never_arms_or_disarms(flavor, vehicle):
    key = (flavor, vehicle)
    for mode in SELECTABLE[key]:
        cond = Conditions(landed=False, setpoints_ready=True)
        for armed in (True, False):
            if mode == "AUTO.TAKEOFF" and not armed:
                continue  # needs an armed vehicle (below)
            start = next(m for m in SELECTABLE[key] if m != mode)
            assert after(flavor, vehicle, start, armed, Event.SET_MODE, cond, mode) == FlightState(mode, armed)
        custom_mode(flavor, vehicle, mode)  # and the HEARTBEAT can carry it
    foreign = "GUIDED" if flavor == "px4" else "OFFBOARD"
    assert "not available" in refused(flavor, vehicle, SELECTABLE[key][0], True, Event.SET_MODE, AIR, foreign)


@pytest.mark.parametrize("vehicle", PX4_VEHICLES)
def test_px4_enters_offboard_only_while_setpoints_arrive(vehicle):
    streaming = Conditions(landed=False, setpoints_ready=True)
    silent = Conditions(landed=False, setpoints_ready=False)
    for armed in (True, False):
        assert after("px4", vehicle, "AUTO.LOITER", armed, Event.SET_MODE, streaming, "OFFBOARD") == FlightState(
            "OFFBOARD", armed
        )
        assert "setpoint" in refused("px4", vehicle, "AUTO.LOITER", armed, Event.SET_MODE, silent, "OFFBOARD")


@pytest.mark.parametrize("vehicle", PX4_VEHICLES)
def test_px4_offboard_loss_fails_safe_to_hold_and_stays_armed(vehicle):
    assert after("px4", vehicle, "OFFBOARD", True, Event.SETPOINT_LOSS, AIR) == FlightState("AUTO.LOITER", True)
    # OFFBOARD can be entered before arming; losing it then leaves the vehicle disarmed, in Hold
    assert after("px4", vehicle, "OFFBOARD", False, Event.SETPOINT_LOSS, GROUND) == FlightState("AUTO.LOITER", False)
    refused("px4", vehicle, "AUTO.LOITER", True, Event.SETPOINT_LOSS, AIR)  # only offboard can lose offboard


@pytest.mark.parametrize("vehicle", PX4_VEHICLES)
def test_px4_takeoff_needs_an_armed_vehicle_and_ends_in_hold(vehicle):
    assert after("px4", vehicle, "AUTO.LOITER", True, Event.TAKEOFF, GROUND) == FlightState("AUTO.TAKEOFF", True)
    assert "not armed" in refused("px4", vehicle, "AUTO.LOITER", False, Event.TAKEOFF, GROUND)
    assert after("px4", vehicle, "AUTO.TAKEOFF", True, Event.TAKEOFF_DONE, AIR) == FlightState("AUTO.LOITER", True)
    refused("px4", vehicle, "OFFBOARD", True, Event.TAKEOFF_DONE, AIR)
    # the mode request too
    assert after("px4", vehicle, "AUTO.LOITER", True, Event.SET_MODE, GROUND, "AUTO.TAKEOFF") == FlightState(
        "AUTO.TAKEOFF", True
    )
    refused("px4", vehicle, "AUTO.LOITER", False, Event.SET_MODE, GROUND, "AUTO.TAKEOFF")


@pytest.mark.parametrize("vehicle", PX4_VEHICLES)
def test_px4_land_needs_a_vehicle_in_the_air_and_disarms_on_touchdown(vehicle):
    for mode in ("AUTO.LOITER", "OFFBOARD"):
        assert after("px4", vehicle, mode, True, Event.LAND, AIR) == FlightState("AUTO.LAND", True)
        assert "ground" in refused("px4", vehicle, mode, True, Event.LAND, GROUND)
        assert after("px4", vehicle, mode, True, Event.SET_MODE, AIR, "AUTO.LAND") == FlightState("AUTO.LAND", True)
        refused("px4", vehicle, mode, True, Event.SET_MODE, GROUND, "AUTO.LAND")
    assert after("px4", vehicle, "AUTO.LAND", True, Event.LANDED, GROUND) == FlightState("AUTO.LAND", False)
    refused("px4", vehicle, "AUTO.LOITER", True, Event.LANDED, GROUND)


@pytest.mark.parametrize("vehicle", PX4_VEHICLES)
def test_px4_orbit_needs_a_vehicle_in_the_air(vehicle):
    for armed in (True, False):
        assert after("px4", vehicle, "AUTO.LOITER", armed, Event.ORBIT, AIR) == FlightState("POSCTL.ORBIT", armed)
    refused("px4", vehicle, "AUTO.LOITER", True, Event.ORBIT, GROUND)
    refused("px4", vehicle, "AUTO.LOITER", True, Event.REPOSITION, AIR)  # not modelled for PX4


def test_arducopter_takes_off_only_in_guided_armed_and_on_the_ground():
    assert after("ardupilot", "copter", "GUIDED", True, Event.TAKEOFF, GROUND) == FlightState("GUIDED", True)
    assert "GUIDED" in refused("ardupilot", "copter", "LOITER", True, Event.TAKEOFF, GROUND)
    refused("ardupilot", "copter", "GUIDED", False, Event.TAKEOFF, GROUND)
    refused("ardupilot", "copter", "GUIDED", True, Event.TAKEOFF, AIR)


def test_arducopter_lands_from_any_mode_and_disarms_on_touchdown():
    for mode in ("GUIDED", "LOITER", "STABILIZE"):
        for cond in (AIR, GROUND):
            for armed in (True, False):
                assert after("ardupilot", "copter", mode, armed, Event.LAND, cond) == FlightState("LAND", armed)
    assert after("ardupilot", "copter", "LAND", True, Event.LANDED, GROUND) == FlightState("LAND", False)
    refused("ardupilot", "copter", "GUIDED", True, Event.LANDED, GROUND)


def test_arducopter_reposition_flies_in_guided_and_the_guided_timeout_keeps_the_mode():
    for armed in (True, False):
        assert after("ardupilot", "copter", "LOITER", armed, Event.REPOSITION, AIR) == FlightState("GUIDED", armed)
    refused("ardupilot", "copter", "LOITER", True, Event.REPOSITION, GROUND)
    refused("ardupilot", "copter", "GUIDED", True, Event.SETPOINT_LOSS, AIR)
    assert "DO_ORBIT" in refused("ardupilot", "copter", "GUIDED", True, Event.ORBIT, AIR)


def test_arduplane_takes_off_in_its_takeoff_mode_then_loiters():
    assert after("ardupilot", "plane", "TAKEOFF", True, Event.TAKEOFF_DONE, AIR) == FlightState("LOITER", True)
    refused("ardupilot", "plane", "GUIDED", True, Event.TAKEOFF_DONE, AIR)
    assert "TAKEOFF mode" in refused("ardupilot", "plane", "MANUAL", True, Event.TAKEOFF, GROUND)
    refused("ardupilot", "plane", "LOITER", True, Event.LAND, AIR)  # NAV_LAND needs a mission


def test_arduplane_reposition_loiters_in_guided_and_needs_a_plane_in_the_air():
    for armed in (True, False):
        assert after("ardupilot", "plane", "LOITER", armed, Event.REPOSITION, AIR) == FlightState("GUIDED", armed)
    refused("ardupilot", "plane", "LOITER", True, Event.REPOSITION, GROUND)
    refused("ardupilot", "plane", "GUIDED", True, Event.SETPOINT_LOSS, AIR)
