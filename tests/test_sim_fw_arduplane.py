"""The ArduPlane GUIDED model (sitl_bridge._fw_arduplane), pure.

Expected values come from ArduPlane's source (cited in the module header) or by hand: MAV_RESULTs of the
guided slew commands, the 3 s attitude hold, the heading P loop (5000 cd/rad) and CHANGE_HEADING's bank limit
atan(accel / g), the L1 loiter's steady bank atan(v^2 / (R g)), RLL2SRV_TCONST's first-order roll response.
"""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.dynamics import VehicleLimits
from sitl_bridge import _fw_arduplane as apl
from sitl_bridge._limit_params import limit_params_for
from sitl_bridge._response import ResponseInput, response_for
from sitl_bridge.vehicle import GRAVITY_MPS2, Circle, VehicleConfig, VehicleState, step

ACCEPTED, DENIED, FAILED = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_FAILED
# like ArduPlane SITL's default plane: 12..30 m/s, bank limited by ROLL_LIMIT_DEG, not by the airframe
AGILE = VehicleLimits(
    v_min_mps=12.0, v_max_mps=30.0, accel_body_x_mps2=(-3.0, 3.0), accel_body_y_mps2=(-15.0, 15.0), r_min_m=0.0
)
CFG = VehicleConfig(kind="plane", limits=AGILE)
# the table the simulated autopilot serves: this module's parameters, then the airframe's (_limit_params)
PARAMS = (
    {d.name: d.default for d in apl.PARAMS}
    | apl.vehicle_param_defaults(CFG)
    | {lp.name: lp.get(CFG) for lp in limit_params_for("ardupilot", "plane").values()}
)
G0 = apl.GuidedCommands()


def test_the_response_registry_picks_this_module_for_an_ardupilot_plane():
    assert response_for("ardupilot", "plane") is apl


def test_defaults_are_arduplanes():
    assert PARAMS["NAVL1_PERIOD"] == 17.0 and PARAMS["NAVL1_DAMPING"] == 0.75  # AP_L1_Control.cpp
    assert PARAMS["GUIDED_P"] == 5000.0 and PARAMS["GUIDED_I"] == 0.0  # Parameters.h guidedHeading
    assert PARAMS["RLL2SRV_TCONST"] == 0.5  # AP_RollController.cpp 2SRV_TCONST
    assert (PARAMS["AIRSPEED_MIN"], PARAMS["AIRSPEED_MAX"]) == (12.0, 30.0)  # the airframe's speed range


def test_a_plane_that_cannot_bank_45_deg_gets_a_longer_l1_period():
    thesis = VehicleConfig(
        kind="plane",
        limits=VehicleLimits(
            v_min_mps=20.0, v_max_mps=30.0, accel_body_x_mps2=(-3.0, 3.0), accel_body_y_mps2=(-3.0, 3.0), r_min_m=500.0
        ),
    )
    d = apl.vehicle_param_defaults(thesis)
    # cruise 25 m/s on r_min 500 m: 1.25 m/s^2 available vs g tan 45 = 9.81: period 17 sqrt(9.81 / 1.25) = 47.6 s
    assert d["NAVL1_PERIOD"] == pytest.approx(17.0 * math.sqrt(GRAVITY_MPS2 / (25.0**2 / 500.0)), abs=0.1)
    assert apl.vehicle_param_defaults(CFG)["NAVL1_PERIOD"] == 17.0


# ----------------------------------------------------------------------------------------------- commands


def test_change_heading_is_accepted_in_guided_only_with_a_valid_heading_and_type():
    ok = dict(heading_type=0, heading_deg=90.0, accel_limit_mps2=5.0, now_s=1.0)
    assert apl.change_heading(G0, in_guided=False, **ok)[0] == FAILED
    assert apl.change_heading(G0, in_guided=True, **ok | {"heading_deg": 360.0})[0] == DENIED
    assert apl.change_heading(G0, in_guided=True, **ok | {"heading_deg": -1.0})[0] == DENIED
    assert apl.change_heading(G0, in_guided=True, **ok | {"heading_type": 7})[0] == DENIED
    result, cmds = apl.change_heading(G0, in_guided=True, **ok)
    assert result == ACCEPTED and cmds.heading_type == "cog" and cmds.heading_rad == pytest.approx(math.pi / 2)
    # wrap_180: 270 deg is -90 deg
    assert apl.change_heading(G0, in_guided=True, **ok | {"heading_deg": 270.0})[1].heading_rad == pytest.approx(
        -math.pi / 2
    )
    # type 2 (HEADING_TYPE_DEFAULT) cancels
    result, cleared = apl.change_heading(cmds, in_guided=True, **ok | {"heading_type": 2})
    assert result == ACCEPTED and cleared.heading_type == "none"


def test_change_heading_accel_limit_is_at_least_005():
    _, cmds = apl.change_heading(G0, in_guided=True, heading_type=0, heading_deg=10.0, accel_limit_mps2=0.0, now_s=0.0)
    assert cmds.heading_accel_limit_mps2 == 0.05  # MAX(packet.param3, 0.05f)


def test_change_speed_checks_mode_type_and_envelope():
    assert (
        apl.change_speed(G0, in_guided=False, params=PARAMS, speed_type=0, airspeed_mps=20.0, accel_mps2=0.0)[0]
        == FAILED
    )
    assert (
        apl.change_speed(G0, in_guided=True, params=PARAMS, speed_type=1, airspeed_mps=20.0, accel_mps2=0.0)[0]
        == DENIED
    )
    assert (
        apl.change_speed(G0, in_guided=True, params=PARAMS, speed_type=0, airspeed_mps=31.0, accel_mps2=0.0)[0]
        == FAILED
    )
    result, cmds = apl.change_speed(G0, in_guided=True, params=PARAMS, speed_type=0, airspeed_mps=25.0, accel_mps2=0.0)
    assert result == ACCEPTED and cmds.airspeed_mps == 25.0 and cmds.airspeed_accel_mps2 == 1000.0


def test_change_altitude_refuses_minus_one_and_zero():
    for z in (-1.0, 0.0):
        assert apl.change_altitude(G0, in_guided=True, z_m=z, down_m=-z, rate_mps=0.0)[0] == DENIED
    assert apl.change_altitude(G0, in_guided=False, z_m=50.0, down_m=-50.0, rate_mps=0.0)[0] == FAILED
    result, cmds = apl.change_altitude(G0, in_guided=True, z_m=50.0, down_m=-50.0, rate_mps=2.0)
    assert result == ACCEPTED and cmds.alt_down_m == -50.0 and cmds.alt_rate_mps == 2.0


def _q_roll(roll: float) -> tuple[float, float, float, float]:
    return (math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0)


def test_attitude_target_is_held_for_3_s_and_ignored_outside_guided():
    cmds = apl.on_attitude_target(G0, in_guided=True, type_mask=0, q=_q_roll(0.3), thrust=0.5, now_s=10.0)
    assert cmds.forced_roll(12.99) == pytest.approx(0.3)
    assert cmds.forced_roll(13.0) is None
    assert cmds.forced_throttle(11.0) == pytest.approx(50.0)
    assert apl.on_attitude_target(G0, in_guided=False, type_mask=0, q=_q_roll(0.3), thrust=0.5, now_s=10.0) == G0
    # GCS_MAVLink_Plane inverts the mask and takes roll if the attitude *or the roll-rate* bit is clear: with
    # attitude and all three rates ignored (0b10000111) only the throttle counts; with only bit 7 it still rolls
    only_thr = apl.on_attitude_target(G0, in_guided=True, type_mask=0b10000111, q=_q_roll(0.3), thrust=0.6, now_s=0.0)
    assert apl.on_attitude_target(
        G0, in_guided=True, type_mask=0b10000000, q=_q_roll(0.3), thrust=0.6, now_s=0.0
    ).forced_roll(0.1) == pytest.approx(0.3)
    assert only_thr.forced_roll(0.1) is None and only_thr.forced_throttle(0.1) == pytest.approx(60.0)


# --------------------------------------------------------------------------------------------- the flight


def _fly(guidance, state: VehicleState, seconds: float, params=PARAMS, each=None, cfg: VehicleConfig = CFG):
    ctrl = None
    dt = cfg.physics_dt_s
    for k in range(round(seconds / dt)):
        g = guidance(k * dt) if callable(guidance) else guidance
        out = apl.respond(ResponseInput(guidance=g, state=state, cfg=cfg, params=params, dt_s=dt), ctrl)
        ctrl = out.ctrl
        state = step(state, g, cfg, None, accel_cmd_ned_mps2=out.accel_ned_mps2)
        if each is not None:
            each(k * dt, state, ctrl)
    return state, ctrl


LOITER = Circle(centre_ne_m=(0.0, 0.0), radius_m=250.0, direction="cw", speed_mps=22.0, down_m=-100.0)


def _on_circle() -> VehicleState:
    return VehicleState(position_ned_m=(250.0, 0.0, -100.0), velocity_air_ned_mps=(0.0, 22.0, 0.0), landed=False)


def test_l1_loiter_holds_the_circle_at_the_coordinated_bank():
    state, ctrl = _fly(apl.ArduPlaneGuided(loiter=LOITER), _on_circle(), 150.0)
    # home at sea level, 100 m up: L1's radius * EAS2TAS^2 = 250 / (1 - 2.25577e-5 * 100)^4.2559 = 252.4 m
    radius = 250.0 / (1.0 - 2.25577e-5 * 100.0) ** 4.2559
    assert math.hypot(*state.position_ned_m[:2]) == pytest.approx(radius, abs=1.0)
    v = PARAMS["AIRSPEED_CRUISE"]
    assert math.degrees(ctrl.roll_rad) == pytest.approx(
        math.degrees(math.atan(v * v / (radius * GRAVITY_MPS2))), abs=0.3
    )
    assert state.airspeed_mps == pytest.approx(PARAMS["AIRSPEED_CRUISE"], abs=0.1)
    assert state.altitude_m == pytest.approx(100.0, abs=0.5)


def test_l1_loiter_is_wider_by_eas2tas_squared_as_in_sitl():
    # ENVIRONMENT.md: SITL loitered about 16 m wider than asked. AP_L1_Control::loiter_radius scales the radius by
    # EAS2TAS^2; at 100 m above CMAC (584 m AMSL), ISA: rho/rho0 = (1 - 2.25577e-5 * 684)^4.2559 = 0.9360,
    # so 250 m becomes 250 / 0.9360 = 267.1 m
    expected = 250.0 / (1.0 - 2.25577e-5 * 684.0) ** 4.2559
    state, _ = _fly(apl.ArduPlaneGuided(loiter=LOITER, home_alt_m=584.0), _on_circle(), 200.0)
    assert math.hypot(*state.position_ned_m[:2]) == pytest.approx(expected, abs=1.0)
    assert expected - 250.0 == pytest.approx(17.1, abs=0.1)


def test_l1_loiter_captures_the_circle_from_outside():
    start = VehicleState(position_ned_m=(-900.0, 0.0, -100.0), velocity_air_ned_mps=(22.0, 0.0, 0.0), landed=False)
    radii: list[float] = []
    _fly(
        apl.ArduPlaneGuided(loiter=LOITER),
        start,
        240.0,
        each=lambda t, s, c: radii.append(math.hypot(*s.position_ned_m[:2])) if t > 120.0 else None,
    )
    assert max(abs(r - 250.0 / (1.0 - 2.25577e-5 * 100.0) ** 4.2559) for r in radii) < 3.0


def test_the_heading_loop_is_p_5000_cd_per_rad_within_the_accel_limit():
    # heading 10 deg right of the course: nav_roll = 5000 cd/rad * 0.1745 rad = 8.73 deg (well inside 45)
    _, cmds = apl.change_heading(
        G0, in_guided=True, heading_type=0, heading_deg=100.0, accel_limit_mps2=20.0, now_s=0.0
    )
    east = VehicleState(position_ned_m=(0.0, 0.0, -100.0), velocity_air_ned_mps=(0.0, 22.0, 0.0), landed=False)
    out = apl.respond(
        ResponseInput(
            guidance=apl.ArduPlaneGuided(loiter=LOITER, commands=cmds), state=east, cfg=CFG, params=PARAMS, dt_s=0.02
        ),
        None,
    )
    assert math.degrees(out.ctrl.nav_roll_rad) == pytest.approx(50.0 * math.radians(10.0), abs=1e-6)
    # an accel limit of 1 m/s^2 caps the bank at atan(1 / g) = 5.82 deg
    _, tight = apl.change_heading(
        G0, in_guided=True, heading_type=0, heading_deg=100.0, accel_limit_mps2=1.0, now_s=0.0
    )
    out = apl.respond(
        ResponseInput(
            guidance=apl.ArduPlaneGuided(loiter=LOITER, commands=tight), state=east, cfg=CFG, params=PARAMS, dt_s=0.02
        ),
        None,
    )
    assert math.degrees(out.ctrl.nav_roll_rad) == pytest.approx(math.degrees(math.atan(1.0 / GRAVITY_MPS2)))


def test_a_heading_persists_with_no_timeout_and_the_roll_lags_rll2srv_tconst():
    _, cmds = apl.change_heading(
        G0, in_guided=True, heading_type=0, heading_deg=180.0, accel_limit_mps2=20.0, now_s=0.0
    )
    rolls: list[float] = []
    state, _ = _fly(
        apl.ArduPlaneGuided(loiter=LOITER, commands=cmds),
        _on_circle(),
        120.0,
        each=lambda t, s, c: rolls.append(c.roll_rad),
    )
    gv = state.velocity_ned_mps
    assert math.degrees(math.atan2(gv[1], gv[0])) % 360.0 == pytest.approx(180.0, abs=0.5)  # south, 2 min later
    assert math.hypot(*state.position_ned_m[:2]) > 1500.0  # not loitering round the guided point
    # a 90 deg error asks for the roll limit at once; after RLL2SRV_TCONST (0.5 s) the roll is at 1 - 1/e of it
    assert math.degrees(rolls[24]) == pytest.approx(PARAMS["ROLL_LIMIT_DEG"] * (1.0 - math.exp(-1.0)), abs=1.5)


def test_a_forced_roll_is_flown_for_3_s_then_guided_loiters():
    last = {"cmds": G0}

    def stream(t: float) -> apl.ArduPlaneGuided:  # SET_ATTITUDE_TARGET every step until 5 s, then nothing
        if t < 5.0:
            last["cmds"] = apl.on_attitude_target(
                G0, in_guided=True, type_mask=0, q=_q_roll(math.radians(-20.0)), thrust=0.45, now_s=t
            )
        return apl.ArduPlaneGuided(loiter=LOITER, commands=last["cmds"])

    navs: dict[float, float] = {}
    _fly(stream, _on_circle(), 9.0, each=lambda t, s, c: navs.__setitem__(round(t, 2), c.nav_roll_rad))
    assert math.degrees(navs[7.9]) == pytest.approx(-20.0)  # the last one (at 4.98 s) is flown until 7.98 s
    assert abs(math.degrees(navs[8.1]) + 20.0) > 1.0  # then the L1 loiter round the guided point banks
