"""The PX4 fixed-wing offboard model (sitl_bridge._fw_px4), pure.

Expected values come from PX4's source and parameter defaults (cited in the module header) or by hand:
the offboard conversion (path radius = |v|^2 / |a_normal|, sign from v x a_normal), NPFG's track-error bound
(ground speed * period * damping) and look-ahead (perpendicular at or beyond the bound, along the path on it),
the coordinated-turn bank atan(v^2 / (R g)), the first-order roll response, and the issue's PX4 SIH runs.
"""

from __future__ import annotations

import math

import pytest

from companion.dynamics import VehicleLimits
from sitl_bridge import _fw_px4 as px4
from sitl_bridge._response import ResponseInput, response_for
from sitl_bridge.vehicle import GRAVITY_MPS2, Circle, Setpoint, Track, VehicleConfig, VehicleState, step

# a small, agile plane like PX4's SIH model: 10..25 m/s, bank limited by FW_R_LIM, not by the airframe
AGILE = VehicleLimits(
    v_min_mps=10.0, v_max_mps=25.0, accel_body_x_mps2=(-3.0, 3.0), accel_body_y_mps2=(-15.0, 15.0), r_min_m=0.0
)
CFG = VehicleConfig(kind="plane", limits=AGILE)
DEFAULTS = {d.name: d.default for d in px4.PARAMS}


def _params(**kw: float) -> dict[str, float]:
    return DEFAULTS | px4.vehicle_param_defaults(CFG) | kw


def test_the_response_registry_picks_this_module_for_a_px4_plane():
    assert response_for("px4", "plane") is px4
    assert response_for("px4", "plane", "ideal").__name__ == "sitl_bridge._ideal"


def test_defaults_are_px4s():
    # fw_mode_manager_params.yaml: NPFG_PERIOD 10 s, NPFG_DAMPING 0.7, FW_R_LIM 50 deg; fw_att_control FW_R_TC 0.4
    assert DEFAULTS["NPFG_PERIOD"] == 10.0 and DEFAULTS["NPFG_DAMPING"] == 0.7
    assert DEFAULTS["FW_R_LIM"] == 50.0 and DEFAULTS["FW_R_TC"] == 0.4
    assert DEFAULTS["FW_AIRSPD_TRIM"] == 15.0
    # the thesis plane flies 20..30 m/s: TECS flies a 15 m/s trim at FW_AIRSPD_MIN, 20 m/s
    thesis = VehicleConfig(
        kind="plane",
        limits=VehicleLimits(
            v_min_mps=20.0, v_max_mps=30.0, accel_body_x_mps2=(-3.0, 3.0), accel_body_y_mps2=(-3.0, 3.0), r_min_m=500.0
        ),
    )
    assert px4.vehicle_param_defaults(thesis)["FW_AIRSPD_TRIM"] == 20.0
    assert px4.vehicle_param_defaults(CFG)["FW_AIRSPD_TRIM"] == 15.0
    # ... and, banking at most atan(20^2 / 500 / g) = 4.7 deg, a period 10 sqrt(g tan 50 / 0.8) = 38.3 s
    assert px4.vehicle_param_defaults(thesis)["NPFG_PERIOD"] == pytest.approx(
        10.0 * math.sqrt(GRAVITY_MPS2 * math.tan(math.radians(50.0)) / (20.0**2 / 500.0)), abs=0.1
    )
    assert px4.vehicle_param_defaults(CFG)["NPFG_PERIOD"] == 10.0


# --------------------------------------------------------------------------------- offboard interpretation


def test_position_velocity_acceleration_is_a_path_with_the_normal_accelerations_curvature():
    # flying east at 20 m/s, 2 m/s^2 towards north (left) and 0.5 m/s^2 along: radius 400/2 = 200 m, ccw
    t = px4.interpret_setpoint(
        Setpoint(position_ne_m=(10.0, 20.0), down_m=-50.0, velocity_ne_mps=(0.0, 20.0), accel_ne_mps2=(2.0, 0.5))
    )
    assert t.kind == "path"
    assert t.point_ne_m == (10.0, 20.0) and t.down_m == -50.0
    assert t.tangent_ne == pytest.approx((0.0, 1.0))
    assert t.curvature_per_m == pytest.approx(-1.0 / 200.0)


def test_the_along_track_acceleration_and_the_speed_only_scale_the_radius():
    base = dict(position_ne_m=(0.0, 0.0), velocity_ne_mps=(10.0, 0.0))
    right = px4.interpret_setpoint(Setpoint(**base, accel_ne_mps2=(0.0, 1.0)))  # type: ignore[arg-type]
    right_and_along = px4.interpret_setpoint(Setpoint(**base, accel_ne_mps2=(5.0, 1.0)))  # type: ignore[arg-type]
    assert right.curvature_per_m == pytest.approx(1.0 / 100.0)  # cw: 10^2 / 1
    assert right_and_along.curvature_per_m == pytest.approx(right.curvature_per_m)
    # twice the speed with the same acceleration: four times the radius (PX4 uses |v|^2 / |a_n|)
    fast = px4.interpret_setpoint(
        Setpoint(position_ne_m=(0.0, 0.0), velocity_ne_mps=(20.0, 0.0), accel_ne_mps2=(0.0, 1.0))
    )
    assert fast.curvature_per_m == pytest.approx(1.0 / 400.0)
    assert fast.tangent_ne == right.tangent_ne


def test_no_acceleration_or_a_purely_along_track_one_is_a_straight_path():
    t = px4.interpret_setpoint(Setpoint(position_ne_m=(0.0, 0.0), velocity_ne_mps=(3.0, 4.0)))
    assert t.kind == "path" and t.curvature_per_m == 0.0 and t.tangent_ne == pytest.approx((0.6, 0.8))
    t = px4.interpret_setpoint(Setpoint(position_ne_m=(0.0, 0.0), velocity_ne_mps=(3.0, 4.0), accel_ne_mps2=(0.6, 0.8)))
    assert t.curvature_per_m == 0.0


def test_position_only_is_a_waypoint_velocity_only_a_bearing():
    assert px4.interpret_setpoint(Setpoint(position_ne_m=(5.0, 6.0), down_m=-30.0)).kind == "waypoint"
    t = px4.interpret_setpoint(Setpoint(velocity_ne_mps=(0.0, -12.0)))
    assert t.kind == "bearing" and t.tangent_ne == pytest.approx((0.0, -1.0))
    assert px4.interpret_setpoint(Setpoint(down_m=-30.0)).kind == "none"


# ---------------------------------------------------------------------------------------------------- NPFG


def test_npfg_on_the_path_flies_its_tangent_and_far_from_it_flies_straight_at_it():
    p = px4.NpfgParams()
    # on the line, flying along it at 15 m/s, no wind: course = tangent (north)
    on = px4.guide_to_path((0.0, 0.0), (15.0, 0.0), (0.0, 0.0), (1.0, 0.0), (0.0, 0.0), 0.0, p)
    assert on.course_rad == pytest.approx(0.0, abs=1e-9)
    # track-error bound = ground speed * period * damping = 15 * 10 * 0.7 = 105 m: beyond it, perpendicular
    far = px4.guide_to_path((0.0, 150.0), (15.0, 0.0), (0.0, 0.0), (1.0, 0.0), (0.0, 0.0), 0.0, p)
    assert far.course_rad == pytest.approx(-math.pi / 2)  # east of a northbound line: head west
    # half the bound: look-ahead pi/2 (1 - 0.5)^2 = pi/8 from the perpendicular
    half = px4.guide_to_path((0.0, -52.5), (15.0, 0.0), (0.0, 0.0), (1.0, 0.0), (0.0, 0.0), 0.0, p)
    assert half.course_rad == pytest.approx(math.pi / 2 - math.pi / 8)


def test_npfg_feeds_the_curvature_forward_on_the_path():
    p = px4.NpfgParams()
    out = px4.guide_to_path((0.0, 0.0), (15.0, 0.0), (0.0, 0.0), (1.0, 0.0), (0.0, 0.0), 1.0 / 200.0, p)
    assert out.lateral_accel_ff_mps2 == pytest.approx(15.0**2 / 200.0)


def test_along_track_position_of_a_path_setpoint_is_ignored():
    # the same line through two points 500 m apart along it: the same guidance
    p = px4.NpfgParams()
    a = px4.guide_to_path((0.0, 20.0), (15.0, 0.0), (0.0, 0.0), (1.0, 0.0), (0.0, 0.0), 0.0, p)
    b = px4.guide_to_path((0.0, 20.0), (15.0, 0.0), (0.0, 0.0), (1.0, 0.0), (500.0, 0.0), 0.0, p)
    assert a == b


# ---------------------------------------------------------------------------------------------- dynamics


def _fly(guidance, state: VehicleState, seconds: float, params: dict[str, float], cfg: VehicleConfig = CFG, each=None):
    ctrl = None
    dt = cfg.physics_dt_s
    for _ in range(round(seconds / dt)):
        out = px4.respond(
            ResponseInput(
                guidance=guidance(state) if callable(guidance) else guidance,
                state=state,
                cfg=cfg,
                params=params,
                dt_s=dt,
            ),
            ctrl,
        )
        ctrl = out.ctrl
        state = step(
            state, guidance(state) if callable(guidance) else guidance, cfg, None, accel_cmd_ned_mps2=out.accel_ned_mps2
        )
        if each is not None:
            each(state, ctrl)
    return state, ctrl


def _east_at(speed: float) -> VehicleState:
    return VehicleState(position_ned_m=(0.0, 0.0, -100.0), velocity_air_ned_mps=(0.0, speed, 0.0), landed=False)


def test_the_streamed_speed_is_ignored_and_tecs_flies_trim():
    # a path stream at 20 m/s: PX4 sets cruising_speed = NAN, TECS holds FW_AIRSPD_TRIM
    sp = Setpoint(position_ne_m=(0.0, 0.0), down_m=-100.0, velocity_ne_mps=(0.0, 20.0))
    state, _ = _fly(Track(setpoint=sp), _east_at(20.0), 60.0, _params(FW_AIRSPD_TRIM=13.7))
    assert state.airspeed_mps == pytest.approx(13.7, abs=0.05)
    assert state.altitude_m == pytest.approx(100.0, abs=0.5)


def test_a_steady_turn_banks_atan_v2_over_rg_coordinated():
    # on a 200 m circle at 15 m/s: bank atan(225 / (200 g)) = 6.54 deg
    circle = Circle(centre_ne_m=(-200.0, 0.0), radius_m=200.0, direction="cw", speed_mps=15.0, down_m=-100.0)
    state, ctrl = _fly(circle, _east_at(15.0), 120.0, _params())
    assert math.degrees(ctrl.roll_rad) == pytest.approx(
        math.degrees(math.atan(225.0 / (200.0 * GRAVITY_MPS2))), abs=0.2
    )
    assert math.dist(state.position_ned_m[:2], (-200.0, 0.0)) == pytest.approx(200.0, abs=1.0)


def test_roll_responds_first_order_with_fw_r_tc_and_stops_at_fw_r_lim():
    # a bearing 90 deg to the right: full lateral acceleration asked at once; after FW_R_TC the roll is at
    # 1 - 1/e of FW_R_LIM (50 deg), and it never exceeds it
    rolls: list[float] = []
    sp = Setpoint(velocity_ne_mps=(0.0, -15.0), down_m=-100.0)  # due west, the plane flies north
    state0 = VehicleState(position_ned_m=(0.0, 0.0, -100.0), velocity_air_ned_mps=(15.0, 0.0, 0.0), landed=False)
    _fly(Track(setpoint=sp), state0, 0.4, _params(), each=lambda s, c: rolls.append(c.roll_rad))
    assert abs(math.degrees(rolls[-1])) == pytest.approx(50.0 * (1.0 - math.exp(-1.0)), abs=0.5)
    rolls.clear()
    _fly(Track(setpoint=sp), state0, 5.0, _params(), each=lambda s, c: rolls.append(c.roll_rad))
    assert max(abs(math.degrees(r)) for r in rolls) <= 50.0 + 1e-9


# ---------------------------------------------------------------------------------- the SIH runs


R_M = 200.0


def _circle_sp(theta: float, speed: float) -> Setpoint:
    un, ue = math.cos(theta), math.sin(theta)
    return Setpoint(
        position_ne_m=(R_M * un, R_M * ue),
        down_m=-100.0,
        velocity_ne_mps=(-speed * ue, speed * un),
        accel_ne_mps2=(-speed * speed / R_M * un, -speed * speed / R_M * ue),
    )


def _circle_run(stream, seconds: float, trim: float = 13.7) -> list[float]:
    """Fly a cw 200 m circle from on it, setpoints at 10 Hz from ``stream(t, state)``; radius errors, m."""
    params = _params(FW_AIRSPD_TRIM=trim)
    state = VehicleState(position_ned_m=(R_M, 0.0, -100.0), velocity_air_ned_mps=(0.0, trim, 0.0), landed=False)
    dt = CFG.physics_dt_s
    ctrl, sp, errs = None, None, []
    for k in range(round(seconds / dt)):
        if k % 5 == 0:
            sp = stream(k * dt, state)
        g = Track(setpoint=sp)  # type: ignore[arg-type]
        out = px4.respond(ResponseInput(guidance=g, state=state, cfg=CFG, params=params, dt_s=dt), ctrl)
        ctrl = out.ctrl
        state = step(state, g, CFG, None, accel_cmd_ned_mps2=out.accel_ned_mps2)
        errs.append(math.hypot(*state.position_ned_m[:2]) - R_M)
    return errs


def test_nearest_point_tangent_centripetal_probe_holds_the_circle():
    # issue 12, real PX4: +6.4 m mean, 8.0 m max, no drift. Here within the same 8 m, and no drift.
    errs = _circle_run(lambda t, s: _circle_sp(math.atan2(s.position_ned_m[1], s.position_ned_m[0]), 13.7), 300.0)
    assert max(abs(e) for e in errs) < 8.0
    third = len(errs) // 3
    assert abs(sum(errs[-third:]) / third) < 8.0


def test_a_time_indexed_stream_faster_than_trim_drifts():
    # issue 12, real PX4: planned 20 m/s, flown 13.7 m/s -> the setpoint runs ahead and the circle is lost
    # (mean 112 m). Here: once the setpoint is a quarter lap ahead the error exceeds 10 m and keeps growing.
    errs = _circle_run(lambda t, s: _circle_sp(20.0 * t / R_M, 20.0), 120.0)
    per_10s = [max(abs(e) for e in errs[k : k + 500]) for k in range(0, len(errs), 500)]
    assert per_10s[0] < 5.0
    assert max(per_10s[4:]) > 50.0
    assert sum(abs(e) > 10.0 for e in errs[len(errs) // 2 :]) > 0.6 * (len(errs) - len(errs) // 2)


def test_a_time_indexed_stream_a_little_faster_than_trim_drifts_slowly():
    # issue 12, real PX4: planned 13-14.5 m/s, flown 13.7 m/s: first lap small, then growing as the setpoint ran
    # ahead. Here planned 14.5 m/s: the first lap (92 s) within 8 m, the third (at 180 s on) off by more.
    errs = _circle_run(lambda t, s: _circle_sp(14.5 * t / R_M, 14.5), 200.0)
    lap = round(92.0 / CFG.physics_dt_s)
    assert max(abs(e) for e in errs[:lap]) < 8.0
    assert max(abs(e) for e in errs[2 * lap :]) > 20.0
