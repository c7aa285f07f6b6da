"""The limit parameters the service reads (issue 16), under each autopilot's names and units, and obeyed.

Expected defaults are the autopilots' own (PX4 ``multicopter_position_control_limits_params.yaml``: MPC_XY_VEL_MAX
12 m/s; ``multicopter_autonomous_params.yaml``: MPC_ACC_HOR 3 m/s^2; ArduCopter ``AC_WPNav.h``: WPNAV_SPEED
1000 cm/s, WPNAV_ACCEL 250 cm/s/s). The plane's are the simulated airframe's, the thesis plane (20..30 m/s,
+-3 m/s^2, r_min 500 m), as an airframe file sets them on a real vehicle.

A name the fixed-wing response module defines itself (simfw's ``_fw_px4``: FW_AIRSPD_TRIM, FW_R_LIM;
``_fw_arduplane``: all of ArduPlane's) is that module's to serve and obey; here it is only checked to be served.
The limit table's own ArduPlane entries are exercised with the ideal response, which has none of its own.
"""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink
from sim_helpers import NAN, Pair

ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
SET_MODE = mavlink.MAV_CMD_DO_SET_MODE
ACCEPTED = mavlink.MAV_RESULT_ACCEPTED


def read(pair: Pair, name: str) -> float:
    new = pair.send(mavlink.MAVLink_param_request_read_message(1, 1, name.encode(), -1))
    values = [m for m in new if m.get_type() == "PARAM_VALUE" and m.param_id == name]
    assert values, f"no PARAM_VALUE for {name}"
    assert values[-1].param_type == mavlink.MAV_PARAM_TYPE_REAL32
    return float(values[-1].param_value)


def write(pair: Pair, name: str, value: float) -> float:
    new = pair.send(mavlink.MAVLink_param_set_message(1, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32))
    return float([m for m in new if m.get_type() == "PARAM_VALUE" and m.param_id == name][-1].param_value)


@pytest.mark.parametrize(
    ("flavor", "name", "value"),
    [
        ("px4", "MPC_XY_VEL_MAX", 12.0),  # m/s
        ("px4", "MPC_ACC_HOR", 3.0),  # m/s^2
        ("ardupilot", "WPNAV_SPEED", 1000.0),  # cm/s
        ("ardupilot", "WPNAV_ACCEL", 250.0),  # cm/s/s
    ],
)
def test_multicopter_caps_have_the_autopilots_defaults_and_units(flavor, name, value):
    assert read(Pair(flavor, "copter"), name) == pytest.approx(value)


@pytest.mark.parametrize(
    ("flavor", "name", "value"),
    [
        ("px4", "FW_AIRSPD_MIN", 20.0),
        ("px4", "FW_AIRSPD_MAX", 30.0),
        ("px4", "NAV_LOITER_RAD", 600.0),
        ("ardupilot", "AIRSPEED_MIN", 20.0),
        ("ardupilot", "AIRSPEED_MAX", 30.0),
        ("ardupilot", "AIRSPEED_CRUISE", 25.0),
        ("ardupilot", "WP_LOITER_RAD", 600.0),
        # a bank limit of atan(3 / g) = 17.0 deg gives the thesis plane's 3 m/s^2
        ("px4", "FW_R_LIM", 17.0),
        ("ardupilot", "ROLL_LIMIT_DEG", 17.0),
    ],
)
def test_plane_limits_are_served_under_the_autopilots_names(flavor, name, value):
    assert name in Pair(flavor, "plane").ap.params  # whoever serves it
    # the airframe's value, from the limit table (the ideal response defines no parameter of its own)
    assert read(Pair(flavor, "plane", response="ideal"), name) == pytest.approx(value, abs=0.05)


def copter_in_position_mode(flavor: str) -> Pair:
    pair = Pair(flavor, "copter")
    if flavor == "px4":
        pair.px4_airborne(20.0)
        pair.setpoint(pos=(0.0, 0.0, -20.0))
        assert pair.result(SET_MODE, 129, 6) == ACCEPTED
    else:
        assert pair.result(SET_MODE, 1, 4) == ACCEPTED  # GUIDED
        assert pair.result(ARM, 1) == ACCEPTED
        assert pair.result(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, 20.0) == ACCEPTED
        pair.run(15.0)
    return pair


@pytest.mark.parametrize(
    ("flavor", "name", "value", "cap_mps"),
    [
        ("px4", "MPC_XY_VEL_MAX", 4.0, 4.0),
        ("ardupilot", "WPNAV_SPEED", 400.0, 4.0),
    ],
)
def test_setting_the_speed_cap_changes_how_fast_the_copter_flies(flavor, name, value, cap_mps):
    peaks = []
    for setting in (None, value):
        pair = copter_in_position_mode(flavor)
        if setting is not None:
            assert write(pair, name, setting) == pytest.approx(setting)
        speeds = []

        def go(t, pair=pair, speeds=speeds):
            pair.setpoint(pos=(400.0, 0.0, -20.0))
            speeds.append(pair.ap.state.airspeed_mps)

        pair.run(40.0, every_s=0.1, each=go)
        peaks.append(max(speeds))
    default_peak, capped_peak = peaks
    assert capped_peak < 1.15 * cap_mps
    assert default_peak > 2.0 * cap_mps


def airborne_px4_plane() -> Pair:
    pair = Pair("px4", "plane")
    pair.px4_airborne(60.0)
    return pair


def test_fw_airspd_max_bounds_the_plane_and_an_invalid_value_is_refused():
    pair = airborne_px4_plane()
    # PX4's TECS flies the trim airspeed in a hold: ask for a fast one first
    assert write(pair, "FW_AIRSPD_TRIM", 28.0) == pytest.approx(28.0)
    pair.run(30.0)
    assert pair.ap.state.airspeed_mps > 26.0
    assert write(pair, "FW_AIRSPD_MAX", 24.0) == pytest.approx(24.0)
    assert pair.ap.limits.v_max_mps == pytest.approx(24.0)
    speeds = []
    pair.run(30.0, each=lambda t: speeds.append(pair.ap.state.airspeed_mps))
    assert max(speeds[-100:]) <= 24.0 + 1e-3
    # below the minimum airspeed: refused, said, old value echoed
    start = len(pair.received)
    assert write(pair, "FW_AIRSPD_MAX", 15.0) == pytest.approx(24.0)
    assert any("FW_AIRSPD_MAX" in t for t in pair.texts(start))


@pytest.mark.parametrize(("flavor", "name"), [("px4", "NAV_LOITER_RAD"), ("ardupilot", "WP_LOITER_RAD")])
def test_the_loiter_radius_parameter_sets_the_hold_circle(flavor, name):
    pair = Pair(flavor, "plane", response="autopilot" if flavor == "px4" else "ideal")
    assert write(pair, name, 900.0) == pytest.approx(900.0)
    if flavor == "px4":
        pair.px4_airborne(60.0)  # AUTO.LOITER after the take-off
    else:
        pair.result(ARM, 1)
        pair.result(SET_MODE, 1, 13)  # TAKEOFF, then LOITER
        pair.run(60.0)
        assert pair.ap.mode == "LOITER"
    points = []
    # half a lap of a 900 m circle at 25 m/s is 113 s: the widest distance between two points is the diameter
    pair.run(130.0, every_s=0.5, each=lambda t: points.append(pair.ap.state.position_ned_m[:2]))
    diameter = max(math.dist(points[0], p) for p in points)
    assert diameter == pytest.approx(1800.0, rel=0.03)
    # and a radius tighter than the plane can turn is refused
    assert write(pair, name, 300.0) == pytest.approx(900.0)


def test_airspeed_cruise_sets_the_arduplane_loiter_speed():
    pair = Pair("ardupilot", "plane", response="ideal")
    assert write(pair, "AIRSPEED_CRUISE", 22.0) == pytest.approx(22.0)
    pair.result(ARM, 1)
    pair.result(SET_MODE, 1, 13)
    pair.run(90.0)
    assert pair.ap.mode == "LOITER"
    assert pair.ap.state.airspeed_mps == pytest.approx(22.0, abs=0.3)
