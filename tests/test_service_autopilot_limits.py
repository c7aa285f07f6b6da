"""Limits from the autopilot's parameters, and configured limits checked against its caps (issue 16, issue 10
row 4: with v_max 12 m/s ArduCopter, whose WPNAV_SPEED is 10 m/s, fell 1.9 s and 20 m behind the setpoints).

Expected values by hand from the parameters' documented units: WPNAV_SPEED / WPNAV_ACCEL in cm/s and cm/s^2
(ArduPilot libraries/AC_WPNav/AC_WPNav.cpp), FW_R_LIM / ROLL_LIMIT_DEG in degrees (lateral acceleration
g tan(roll): tan 50 deg = 1.19175, times 9.80665 = 11.687 m/s^2), MPC_* in m/s and m/s^2.
"""

from __future__ import annotations

import math
import struct

import pytest
from test_service_core import Rig, acks

from companion.dynamics import VehicleLimits
from companion.errors import ConfigError
from companion.service._autopilot_limits import (
    cap_violations,
    decode_param_value,
    limits_from_params,
    parameter_names,
)
from companion.service._config import config_from_dict
from companion.service._core import Log
from companion.service._events import ParamValue, SendParamRequestRead

#: (v_min 1 m/s, not 0: these tests are about the parameters, not about planning from a hover)
COPTER_TOML = VehicleLimits(
    v_min_mps=1.0, v_max_mps=8.0, accel_body_x_mps2=(-2.0, 2.0), accel_body_y_mps2=(-2.0, 2.0), r_min_m=0.0
)
PLANE_TOML = VehicleLimits(
    v_min_mps=12.0, v_max_mps=25.0, accel_body_x_mps2=(-3.0, 3.0), accel_body_y_mps2=(-3.0, 3.0), r_min_m=0.0
)


def test_arducopter_wpnav_in_centimetres() -> None:
    lim, src, warnings = limits_from_params(
        "ardupilot", "copter", {"WPNAV_SPEED": 1000.0, "WPNAV_ACCEL": 250.0}, COPTER_TOML
    )
    assert lim.v_max_mps == pytest.approx(10.0)
    assert lim.accel_body_x_mps2 == pytest.approx((-2.5, 2.5)) and lim.accel_body_y_mps2 == pytest.approx((-2.5, 2.5))
    assert lim.v_min_mps == 1.0 and warnings == []  # no autopilot parameter: the TOML's
    assert any(s.field == "v_max_mps" and "WPNAV_SPEED = 1000" in s.source for s in src)


def test_px4_multicopter_defaults() -> None:
    lim, _, _ = limits_from_params("px4", "copter", {"MPC_XY_VEL_MAX": 12.0, "MPC_ACC_HOR": 3.0}, COPTER_TOML)
    assert (lim.v_max_mps, lim.accel_body_y_mps2) == (12.0, (-3.0, 3.0))


def test_px4_fixed_wing_bank_limit_is_a_lateral_acceleration() -> None:
    lim, _, _ = limits_from_params(
        "px4",
        "plane",
        {"FW_AIRSPD_MIN": 10.0, "FW_AIRSPD_MAX": 20.0, "FW_R_LIM": 50.0, "NAV_LOITER_RAD": 80.0},
        PLANE_TOML,
    )
    assert (lim.v_min_mps, lim.v_max_mps) == (10.0, 20.0)
    assert lim.accel_body_y_mps2[1] == pytest.approx(11.687, abs=1e-3)
    assert lim.accel_body_x_mps2 == (-3.0, 3.0)  # no autopilot parameter: the TOML's


def test_arduplane_older_names_in_centidegrees() -> None:
    lim, src, _ = limits_from_params(
        "ardupilot", "plane", {"ARSPD_FBW_MIN": 9.0, "ARSPD_FBW_MAX": 22.0, "LIM_ROLL_CD": 4500.0}, PLANE_TOML
    )
    assert (lim.v_min_mps, lim.v_max_mps) == (9.0, 22.0)
    assert lim.accel_body_y_mps2[1] == pytest.approx(9.80665, abs=1e-4)  # g tan 45 deg
    assert "AIRSPEED_MIN" in parameter_names("ardupilot", "plane") and "ROLL_LIMIT_DEG" in parameter_names(
        "ardupilot", "plane"
    )
    assert any("LIM_ROLL_CD = 4500" in s.source for s in src)


def test_a_missing_parameter_falls_back_to_the_toml_with_a_warning() -> None:
    lim, _, warnings = limits_from_params("ardupilot", "copter", {"WPNAV_SPEED": 1000.0}, COPTER_TOML)
    assert lim.v_max_mps == 10.0 and lim.accel_body_x_mps2 == (-2.0, 2.0)
    assert any("WPNAV_ACCEL" in w and "limits.accel_body_x_mps2" in w for w in warnings)


def test_configured_limits_beyond_the_caps_are_named() -> None:
    toml = VehicleLimits(
        v_min_mps=0.0, v_max_mps=12.0, accel_body_x_mps2=(-3.0, 3.0), accel_body_y_mps2=(-2.0, 2.0), r_min_m=0.0
    )
    problems = cap_violations(toml, "ardupilot", "copter", {"WPNAV_SPEED": 1000.0, "WPNAV_ACCEL": 250.0})
    assert len(problems) == 2
    assert "limits.v_max_mps 12 m/s" in problems[0] and "WPNAV_SPEED = 1000" in problems[0] and "10 m/s" in problems[0]
    assert "limits.accel_body_x_mps2 3" in problems[1] and "WPNAV_ACCEL" in problems[1]
    assert cap_violations(COPTER_TOML, "ardupilot", "copter", {"WPNAV_SPEED": 1000.0, "WPNAV_ACCEL": 250.0}) == []
    assert cap_violations(toml, "ardupilot", "copter", {}) == []  # nothing answered: nothing to check against


def test_px4_int32_parameters_are_packed_bytewise() -> None:
    packed = struct.unpack("<f", struct.pack("<i", 3))[0]
    assert decode_param_value("px4", packed, 6) == 3.0
    assert decode_param_value("ardupilot", 1000.0, 4) == 1000.0  # ArduPilot casts


def test_source_key_is_validated() -> None:
    assert config_from_dict({"limits": {"source": "autopilot"}}).limits_source == "autopilot"
    with pytest.raises(ConfigError, match=r"limits\.source"):
        config_from_dict({"limits": {"source": "params"}})


# ------------------------------------------------------------------------------ the core, scripted PARAM_VALUE


def _logs(rig: Rig) -> str:
    return " | ".join(o.text for o in rig.out if isinstance(o, Log))


def _asked(rig: Rig) -> list[str]:
    return [o.param_id for o in rig.out if isinstance(o, SendParamRequestRead)]


def test_autopilot_sourced_limits_are_read_then_requests_are_taken() -> None:
    rig = Rig(flavor="ardupilot", kind="copter", limits=COPTER_TOML, limits_source="autopilot", default_speed_mps=5.0)
    (ack,) = acks(rig.orbit(radius=100.0, speed=5.0))
    assert ack.result == 1  # TEMPORARILY_REJECTED: the limits are being read
    rig.run(0.1)
    assert _asked(rig) == ["WPNAV_SPEED", "WPNAV_ACCEL"]
    rig.feed(ParamValue(1, "WPNAV_SPEED", 1000.0, 4))
    rig.feed(ParamValue(1, "WPNAV_ACCEL", 250.0, 4))
    rig.run(1.1)
    rig.feed(ParamValue(1, "WPNAV_SPEED", 9999.0, 4))  # an answer after the limits settled changes nothing
    assert rig.core.limits_ready and rig.core.limit_problems == []
    assert rig.core.cfg.limits.v_max_mps == pytest.approx(9.0)  # 10 m/s less the 10 % margin
    assert rig.core.cfg.limits.accel_body_y_mps2 == pytest.approx((-2.5, 2.5))
    assert "limits.v_max_mps = 9.0 from WPNAV_SPEED = 1000" in _logs(rig)
    (ack,) = acks(rig.orbit(radius=100.0, speed=5.0))
    assert ack.result != 1  # no longer waiting (the rig's 20 m/s loiter is beyond 10 m/s: DENIED by the planner)


def test_unanswered_parameters_are_asked_three_times_then_the_toml_is_used() -> None:
    rig = Rig(flavor="ardupilot", kind="copter", limits=COPTER_TOML, limits_source="autopilot")
    rig.feed(ParamValue(1, "WPNAV_SPEED", 1200.0, 4))
    rig.run(4.0)
    assert _asked(rig).count("WPNAV_ACCEL") == 3
    assert rig.core.limits_ready
    assert rig.core.cfg.limits.v_max_mps == pytest.approx(12.0 * 0.9)
    assert rig.core.cfg.limits.accel_body_x_mps2 == (-2.0, 2.0)
    assert "WPNAV_ACCEL not read: the configured -2, 2 is used" in _logs(rig)


def test_a_configured_limit_beyond_the_cap_refuses_requests_naming_the_parameter() -> None:
    lim = VehicleLimits(
        v_min_mps=20.0, v_max_mps=30.0, accel_body_x_mps2=(-3.0, 3.0), accel_body_y_mps2=(-3.0, 3.0), r_min_m=500.0
    )
    rig = Rig(limits=lim)  # PX4 plane, limits.source = "config"
    rig.run(0.1)
    for name, value in (("FW_AIRSPD_MIN", 15.0), ("FW_AIRSPD_MAX", 25.0), ("FW_R_LIM", 50.0), ("NAV_LOITER_RAD", 80.0)):
        rig.feed(ParamValue(1, name, value, 9))
    rig.run(1.1)
    assert rig.core.limit_problems and "FW_AIRSPD_MAX = 25" in rig.core.limit_problems[0]
    (ack,) = acks(rig.orbit())
    assert ack.result == 2 and "limits.v_max_mps 30 m/s is above the autopilot's FW_AIRSPD_MAX" in rig.core.last_refusal
    assert math.isclose(rig.core.cfg.limits.v_max_mps, 30.0)  # refused, not clamped


def test_codec_round_trip_of_the_parameter_messages() -> None:
    from pymavlink.dialects.v20 import common as mavlink

    from companion.service._codec import MavlinkCodec

    codec = MavlinkCodec(system_id=1, component_id=191)
    frame = codec.encode(SendParamRequestRead(1, 1, "WPNAV_SPEED"))
    msg = mavlink.MAVLink(None).parse_char(frame)
    assert msg.get_type() == "PARAM_REQUEST_READ" and msg.param_id == "WPNAV_SPEED" and msg.param_index == -1
    ap = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    (ev,) = codec.decode(ap.param_value_encode(b"WPNAV_SPEED", 1000.0, 4, 500, 17).pack(ap))
    assert ev == ParamValue(1, "WPNAV_SPEED", 1000.0, 4)


# ------------------------------------------------------------- a margin below the multicopter's velocity cap


def test_autopilot_sourced_multicopter_speed_keeps_a_margin_below_the_cap() -> None:
    lim, src, _ = limits_from_params(
        "px4", "copter", {"MPC_XY_VEL_MAX": 12.0, "MPC_ACC_HOR": 3.0}, COPTER_TOML, speed_margin=0.1
    )
    assert lim.v_max_mps == pytest.approx(10.8)  # 12 * 0.9
    assert any("MPC_XY_VEL_MAX = 12" in s.source and "10 %" in s.source for s in src)
    plane, _, _ = limits_from_params("px4", "plane", {"FW_AIRSPD_MAX": 20.0}, PLANE_TOML, speed_margin=0.1)
    assert plane.v_max_mps == 20.0  # airspeed is TECS's business, not a position loop's


def test_why_the_margin_px4_constrain_xy_keeps_a_vehicle_at_the_cap_behind() -> None:
    """PX4's ControlMath::constrainXY (as the simulator models it, PositionControl.cpp _positionControl): the
    velocity setpoint is the feed-forward plus MPC_XY_P (0.95 /s) times the position error, limited to
    MPC_XY_VEL_MAX by shortening the feed-forward. A vehicle 10 m behind a plan at the cap flies the cap: it never
    catches up; with the plan at 90 % of it, it closes the gap at the remaining 1.2 m/s."""
    from sitl_bridge._mc_px4 import constrain_xy

    correction = (0.95 * 10.0, 0.0)  # 10 m behind, straight north
    assert constrain_xy(correction, (12.0, 0.0), 12.0)[0] == pytest.approx(12.0)  # = the plan's: lag stays
    assert constrain_xy(correction, (10.8, 0.0), 12.0)[0] - 10.8 == pytest.approx(1.2)  # closes at 1.2 m/s


def test_a_configured_speed_inside_the_margin_is_warned_about() -> None:
    from companion.service._autopilot_limits import cap_warnings

    at_cap = VehicleLimits(
        v_min_mps=1.0, v_max_mps=10.0, accel_body_x_mps2=(-2.5, 2.5), accel_body_y_mps2=(-2.5, 2.5), r_min_m=0.0
    )
    (w,) = cap_warnings(at_cap, "ardupilot", "copter", {"WPNAV_SPEED": 1000.0}, speed_margin=0.1)
    assert "WPNAV_SPEED = 1000" in w and "catch up" in w
    assert cap_warnings(COPTER_TOML, "ardupilot", "copter", {"WPNAV_SPEED": 1000.0}, speed_margin=0.1) == []
