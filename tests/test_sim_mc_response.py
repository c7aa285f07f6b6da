"""Multicopter position control like PX4's and ArduCopter's: lag, overshoot and caps of the right size.

Expected values come from outside the code under test:

- ArduCopter SITL (ENVIRONMENT.md, run by hand): a step from hover to 5 m/s lags 6.5 m and overshoots to 7.7 m/s;
  a 50 m circle fed position + velocity is held to about 0.5 m, about 0.2 m with the acceleration fed forward.
  By hand: the shaped target reaches 5 m/s at WPNAV_ACCEL 2.5 m/s^2 with PSC_JERK_XY 5 m/s^3 in
  v/a + a/j = 2.5 s, so it falls v (v/a + a/j) / 2 = 6.25 m behind a point that starts at 5 m/s.
- PX4's documented gains (MPC_XY_P 0.95 /s, MPC_XY_VEL_P_ACC 1.8 /s): the cascade's error obeys
  e'' + kv e' + kv kp e = 0, so a step of v0 in the setpoint's velocity peaks at
  (v0 / wn) exp(-zeta phi / sqrt(1 - zeta^2)), wn = sqrt(kv kp), phi = atan(sqrt(1 - zeta^2) / zeta): 1.77 m for 5 m/s.
  On a circle fed position + velocity only, the error is |w^2 R / (kv kp - w^2 + i kv w)| (0.75 m for 8 m/s on 50 m).
- The SITL airframes' drag (PX4 SIH ``SIH_KDV``, ArduPilot ``SIM_Frame.h`` refSpd/refAngle) and the tilt limits
  give top speeds of 9.81 m/s (PX4, 45 deg) and 11.46 m/s (ArduCopter, 30 deg): a 12 m/s plan falls behind by the
  difference every second (the last tests).
"""

from __future__ import annotations

import cmath
import math

import pytest

from sitl_bridge._response import ResponseInput, response_for
from sitl_bridge.vehicle import DEFAULT_COPTER_LIMITS, Setpoint, Track, VehicleConfig, VehicleState, step

COPTER = VehicleConfig(kind="copter", limits=DEFAULT_COPTER_LIMITS)
MODE = {"px4": "OFFBOARD", "ardupilot": "GUIDED"}


def fly(flavor, ref, duration_s, *, rate_hz=20.0, response="autopilot", params=None):
    """Feed ``ref(t)`` at ``rate_hz`` to the flavour's response and the airframe; return the states."""
    mod = response_for(flavor, "copter", response)
    prm = {p.name: p.default for p in mod.PARAMS} | (params or {})
    state = VehicleState(position_ned_m=(0.0, 0.0, -20.0), landed=False)
    ctrl, sp, next_sp, states = None, None, 0.0, []
    for _ in range(round(duration_s / COPTER.physics_dt_s)):
        if state.t_s >= next_sp - 1e-9:
            sp, next_sp = ref(state.t_s), next_sp + 1.0 / rate_hz
        guidance = Track(setpoint=sp)
        out = mod.respond(
            ResponseInput(
                guidance=guidance, state=state, cfg=COPTER, params=prm, dt_s=COPTER.physics_dt_s, mode=MODE[flavor]
            ),
            ctrl,
        )
        ctrl = out.ctrl
        state = step(state, guidance, COPTER, accel_cmd_ned_mps2=out.accel_ned_mps2)
        states.append(state)
    return states


def moving_point(v_mps):
    """A point that starts at the hovering vehicle and moves north at ``v_mps`` at once (a step)."""
    return lambda t: Setpoint(position_ne_m=(v_mps * t, 0.0), down_m=-20.0, velocity_ne_mps=(v_mps, 0.0))


def circle(radius_m, v_mps, *, accel=True):
    w = v_mps / radius_m

    def ref(t):
        th = w * t
        return Setpoint(
            position_ne_m=(radius_m * math.sin(th), radius_m * (1.0 - math.cos(th))),
            down_m=-20.0,
            velocity_ne_mps=(v_mps * math.cos(th), v_mps * math.sin(th)),
            accel_ne_mps2=(-v_mps * w * math.sin(th), v_mps * w * math.cos(th)) if accel else None,
        )

    return ref


def circle_error_m(states, ref, after_s):
    """Mean distance to the timed setpoint once settled."""
    d = [math.dist(s.position_ned_m[:2], ref(s.t_s).position_ne_m) for s in states if s.t_s >= after_s]
    return sum(d) / len(d)


def step_lag_and_peak(states, v_mps):
    lag = max(v_mps * s.t_s - s.position_ned_m[0] for s in states)
    return lag, max(s.velocity_ned_mps[0] for s in states)


def test_arducopter_step_lags_and_overshoots_like_sitl():
    lag, peak = step_lag_and_peak(fly("ardupilot", moving_point(5.0), 25.0), 5.0)
    # SITL: 6.5 m and 7.7 m/s; by hand 6.25 m for the shaped target alone
    assert 5.0 < lag < 8.0
    assert 6.5 < peak < 9.5


def test_px4_step_lag_is_the_cascade_of_its_documented_gains():
    kp, kv, v0 = 0.95, 1.8, 5.0
    wn = math.sqrt(kp * kv)
    zeta = kv / (2.0 * wn)
    root = math.sqrt(1.0 - zeta * zeta)
    e_peak = v0 / wn * math.exp(-zeta * math.atan(root / zeta) / root)  # 1.77 m
    lag, peak = step_lag_and_peak(fly("px4", moving_point(v0), 20.0), v0)
    # the attitude response (1 / MC_ROLL_P = 0.15 s) and the D term add a little to the ideal cascade
    assert e_peak * 0.9 < lag < e_peak * 1.6
    assert v0 < peak < 1.6 * v0
    # ArduCopter's shaping makes it lag far more than PX4, which has no trajectory generator in offboard
    ardu_lag, _ = step_lag_and_peak(fly("ardupilot", moving_point(v0), 25.0), v0)
    assert ardu_lag > 2.0 * lag


@pytest.mark.parametrize("flavor", ["px4", "ardupilot"])
def test_consistent_circle_setpoints_are_tracked_closely_and_without_acc_less_so(flavor):
    radius, v = 50.0, 8.0
    with_acc = circle_error_m(fly(flavor, circle(radius, v), 70.0), circle(radius, v), 40.0)
    without = circle_error_m(fly(flavor, circle(radius, v, accel=False), 70.0), circle(radius, v), 40.0)
    # ArduCopter SITL: about 0.2 m with acceleration, 0.5 m without (50 m circle)
    assert with_acc < 0.3
    assert without > with_acc
    assert without < 1.5
    if flavor == "px4":
        kp, kv, w = 0.95, 1.8, v / radius
        predicted = abs(w * w * radius / complex(kv * kp - w * w, kv * w))  # 0.75 m (no integrator)
        assert 0.3 * predicted < without < 1.5 * predicted
        assert cmath.isfinite(predicted)


def far_target(t):
    return Setpoint(position_ne_m=(500.0, 0.0), down_m=-20.0)


@pytest.mark.parametrize(
    ("flavor", "name", "value", "cap_mps"),
    [
        ("px4", "MPC_XY_VEL_MAX", 5.0, 5.0),
        ("ardupilot", "WPNAV_SPEED", 500.0, 5.0),  # cm/s
    ],
)
def test_the_speed_parameter_caps_a_far_position_target(flavor, name, value, cap_mps):
    default_peak = max(s.airspeed_mps for s in fly(flavor, far_target, 40.0))
    capped_peak = max(s.airspeed_mps for s in fly(flavor, far_target, 40.0, params={name: value}))
    assert capped_peak < 1.15 * cap_mps  # the velocity setpoint is capped; the vehicle overshoots it a little
    assert default_peak > cap_mps + 3.0  # the defaults (12 m/s, 10 m/s) are flown


def test_wpnav_accel_sets_how_fast_arducopter_catches_a_step():
    slow, _ = step_lag_and_peak(fly("ardupilot", moving_point(5.0), 25.0), 5.0)
    quick, _ = step_lag_and_peak(fly("ardupilot", moving_point(5.0), 25.0, params={"WPNAV_ACCEL": 500.0}), 5.0)
    # by hand, v (v/a + a/j) / 2: 6.25 m at 2.5 m/s^2, 5.0 m at 5 m/s^2 (jerk 5 m/s^3)
    assert abs(slow - 6.25) < 0.25 * 6.25
    assert abs(quick - 5.0) < 0.25 * 5.0
    assert quick < slow - 0.5


@pytest.mark.parametrize("flavor", ["px4", "ardupilot"])
def test_the_ideal_response_has_none_of_the_autopilot_lag(flavor):
    ideal, _ = step_lag_and_peak(fly(flavor, moving_point(5.0), 20.0, response="ideal"), 5.0)
    real, _ = step_lag_and_peak(fly(flavor, moving_point(5.0), 20.0), 5.0)
    assert ideal < real


# --- on the airframes the real SITL flights used: their drag is what a 12 m/s plan runs into -------------------
#
# PX4 SIH quad: D = -SIH_KDV V with SIH_KDV 1 N/(m/s), SIH_MASS 1 kg; at MPC_TILTMAX_AIR 45 deg the thrust gives
# g tan 45 = 9.81 m/s^2, so the top speed is 9.81 m/s. ArduPilot SITL quad: quadratic drag calibrated to 15.08 m/s
# at 45 deg (SIM_Frame.h), so at ANGLE_MAX 30 deg the top speed is 15.08 sqrt(tan 30 / tan 45) = 11.46 m/s.
PX4_TOP_MPS = 9.81
ARDU_TOP_MPS = 15.08 * math.sqrt(math.tan(math.radians(30.0)))


def fly_line_on_sitl_airframe(flavor, v_mps, duration_s):
    """A vehicle already at ``v_mps`` north, fed a point moving north at ``v_mps``; returns the lag history."""
    from sitl_bridge.vehicle import SITL_COPTER_DRAG

    k_lin, c_quad = SITL_COPTER_DRAG[flavor]
    cfg = VehicleConfig(
        kind="copter", limits=DEFAULT_COPTER_LIMITS, drag_linear_per_s=k_lin, drag_quadratic_per_m=c_quad
    )
    mod = response_for(flavor, "copter")
    prm = {p.name: p.default for p in mod.PARAMS}
    state = VehicleState(position_ned_m=(0.0, 0.0, -20.0), velocity_air_ned_mps=(v_mps, 0.0, 0.0), landed=False)
    ctrl, lags, speeds = None, [], []
    for _ in range(round(duration_s / cfg.physics_dt_s)):
        sp = Setpoint(
            position_ne_m=(v_mps * state.t_s, 0.0), down_m=-20.0, velocity_ne_mps=(v_mps, 0.0), accel_ne_mps2=(0.0, 0.0)
        )
        guidance = Track(setpoint=sp)
        out = mod.respond(
            ResponseInput(
                guidance=guidance, state=state, cfg=cfg, params=prm, dt_s=cfg.physics_dt_s, mode=MODE[flavor]
            ),
            ctrl,
        )
        ctrl = out.ctrl
        state = step(state, guidance, cfg, accel_cmd_ned_mps2=out.accel_ned_mps2)
        lags.append(v_mps * state.t_s - state.position_ned_m[0])
        speeds.append(state.airspeed_mps)
    return lags, speeds


@pytest.mark.parametrize(("flavor", "top_mps"), [("px4", PX4_TOP_MPS), ("ardupilot", ARDU_TOP_MPS)])
def test_a_12_mps_plan_outruns_the_sitl_airframe_and_the_lag_grows(flavor, top_mps):
    # issue 10 rows 4 and 5: real PX4 ran 13.5 m behind the timed setpoint, ArduCopter with v_max 12 up to 20 m
    lags, speeds = fly_line_on_sitl_airframe(flavor, 12.0, 40.0)
    assert max(speeds[-500:]) < top_mps + 0.1  # the last 10 s: at the tilt-limited top speed
    assert max(speeds[-500:]) > top_mps - 0.3
    # behind by about (12 - top) m/s once the vehicle has slowed to its top speed
    expected_growth_m = (12.0 - top_mps) * 10.0
    assert lags[-1] - lags[-501] == pytest.approx(expected_growth_m, rel=0.15)
    assert lags[-1] > 10.0


@pytest.mark.parametrize(("flavor", "v_mps"), [("px4", 8.0), ("ardupilot", 10.0)])
def test_within_the_airframes_top_speed_the_drag_lag_is_caught_up(flavor, v_mps):
    lags, _ = fly_line_on_sitl_airframe(flavor, v_mps, 60.0)
    assert max(lags) > 0.2  # drag opens a lag at first, until the integrators carry it
    assert abs(lags[-1]) < 0.5


def test_mpc_acc_hor_caps_px4s_auto_modes_but_not_offboard():
    # PX4 feeds MPC_ACC_HOR to GotoControl and the auto flight tasks only (MulticopterPositionControl.cpp:
    # _goto_control.setParamMpcAccHor); an offboard setpoint reaches PositionControl unsmoothed
    mod = response_for("px4", "copter")
    prm = {p.name: p.default for p in mod.PARAMS} | {"MPC_ACC_HOR": 2.0}
    state = VehicleState(position_ned_m=(0.0, 0.0, -20.0), landed=False)
    guidance = Track(setpoint=Setpoint(position_ne_m=(200.0, 0.0), down_m=-20.0))
    peak = {}
    for mode in ("AUTO.LOITER", "OFFBOARD"):
        ctrl, accels = None, []
        for _ in range(100):  # 2 s
            out = mod.respond(
                ResponseInput(
                    guidance=guidance, state=state, cfg=COPTER, params=prm, dt_s=COPTER.physics_dt_s, mode=mode
                ),
                ctrl,
            )
            ctrl = out.ctrl
            accels.append(math.hypot(*out.accel_ned_mps2[:2]))
        peak[mode] = max(accels)
    assert peak["AUTO.LOITER"] <= 2.0 + 1e-9
    assert peak["OFFBOARD"] > 5.0  # up to g tan(MPC_TILTMAX_AIR)
