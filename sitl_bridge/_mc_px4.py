"""PX4 multicopter position control, as an offboard setpoint goes through it (PX4 main, mc_pos_control).

What PX4 does with a SET_POSITION_TARGET_LOCAL_NED in OFFBOARD (sources: PX4/PX4-Autopilot, the stored versions
named by commit; line numbers counted in those files):

- No trajectory generator in between. The mavlink receiver publishes ``trajectory_setpoint`` directly and
  ``MulticopterPositionControl::Run`` hands it to ``PositionControl`` unchanged
  (``src/modules/mc_pos_control/MulticopterPositionControl.cpp`` @0148665: ``_trajectory_setpoint_sub.update(
  &_setpoint)`` at ``:435``, then ``_control.setInputSetpoint(_setpoint)`` at ``:544``); the jerk-limited
  smoothing (``MPC_ACC_HOR``, ``MPC_JERK_AUTO``) sits in ``GotoControl`` / the auto flight tasks, which offboard
  does not use (``_goto_control.setParamMpcAccHor`` at ``:199`` is the only consumer of ``MPC_ACC_HOR`` there).
  A setpoint is held until the next one arrives: PX4 does not extrapolate it. Hence :data:`AUTO_MODES` only are
  limited to ``MPC_ACC_HOR``.
- Position loop (``src/modules/mc_pos_control/PositionControl/PositionControl.cpp:120-131`` @0e548f0,
  ``_positionControl``):
  ``vel_sp = vel_ff + MPC_XY_P * (pos_sp - pos)``, and the horizontal velocity is limited to ``MPC_XY_VEL_MAX`` by
  ``ControlMath::constrainXY`` (``:128``), which keeps the position correction first and scales the feed-forward
  down.
  ``MPC_XY_VEL_MAX`` comes from ``setVelocityLimits(max_speed_xy, ...)`` in ``MulticopterPositionControl::Run``
  (``MulticopterPositionControl.cpp:533`` ``float max_speed_xy = _param_mpc_xy_vel_max.get();``, ``:539``).
- Velocity loop (``PositionControl.cpp:133-182``, ``_velocityControl``): PID in acceleration units,
  ``acc = MPC_XY_VEL_P_ACC * vel_err + integral - MPC_XY_VEL_D_ACC * accel_estimate`` plus the acceleration
  feed-forward; the derivative uses the velocity derivative low-passed at ``MPC_VELD_LP`` (5 Hz)
  (``set_vehicle_states``, ``MulticopterPositionControl.cpp:337``); tracking anti-windup
  ``vel_err -= (2 / P) * (unsaturated - saturated)`` (``PositionControl.cpp:173-174``).
- Acceleration to attitude (``PositionControl.cpp:184-194``, ``_accelerationControl``): the tilt is limited to
  ``MPC_TILTMAX_AIR`` (``ControlMath::limitTilt``, ``:188``), which bounds the horizontal acceleration to
  ``g tan(MPC_TILTMAX_AIR)`` (9.8 m/s^2 at 45 deg).
- Defaults: ``multicopter_position_control_limits_params.yaml`` @0d67d76: ``MPC_XY_VEL_MAX`` 12 m/s (``:5-12``),
  ``MPC_TILTMAX_AIR`` 45 deg (``:48-55``); ``multicopter_position_control_gain_params.yaml`` @2c9fc03: ``MPC_XY_P``
  0.95 (``:15-20``), ``MPC_XY_VEL_P_ACC`` 1.8 (``:35-40``), ``MPC_XY_VEL_I_ACC`` 0.4 (``:55-62``),
  ``MPC_XY_VEL_D_ACC`` 0.2 (``:77-82``). ``MPC_ACC_HOR`` 3 m/s^2 (``multicopter_autonomous_params.yaml:103-109``
  @27a05b2), ``MPC_VELD_LP`` 5 Hz (``multicopter_position_control_params.yaml:68-73`` @3f37953), ``MC_ROLL_P``
  6.5 /s (``src/modules/mc_att_control/mc_att_control_params.c:54`` @03e7435).
- Below the position controller the airframe tilts with the attitude loop's first-order response, time constant
  ``1 / MC_ROLL_P`` (0.15 s): the one piece of vehicle dynamics modelled here.

What this means for the service: fed consistent position + velocity + acceleration, PX4's position control has
no lag of its own beyond the tilt response (a few centimetres on a copter-sized circle). Velocity without the
acceleration feed-forward leaves errors of ``w^2 R / |kv kp - w^2 + i kv w|`` on a circle, and a step in the
setpoint is followed with the cascade's damping ratio of about 0.7. The lag the real SIH flights showed comes
from the airframe: its drag (``SIH_KDV``, :data:`sitl_bridge.vehicle.SITL_COPTER_DRAG`) must be carried by the
velocity loop's integrator, and beyond 9.8 m/s the 45 deg tilt limit cannot carry it at all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from sitl_bridge._mc_common import limit_norm, target_of, tilt_lag, vertical_accel_mps2
from sitl_bridge._response import ParamDef, ResponseInput, ResponseOutput
from sitl_bridge.vehicle import GRAVITY_MPS2, command_accel

__all__ = ["AUTO_MODES", "PARAMS", "Px4McState", "constrain_xy", "respond"]

Vec2 = tuple[float, float]

_LIM = "src/modules/mc_pos_control/multicopter_position_control_limits_params.yaml"
_GAIN = "src/modules/mc_pos_control/multicopter_position_control_gain_params.yaml"
PARAMS: tuple[ParamDef, ...] = (
    ParamDef(name="MPC_XY_VEL_MAX", default=12.0, unit="m/s", lo=0.0, hi=20.0, source=f"{_LIM}:5-12"),
    ParamDef(
        name="MPC_ACC_HOR",
        default=3.0,
        unit="m/s^2",
        lo=2.0,
        hi=15.0,
        source="src/modules/mc_pos_control/multicopter_autonomous_params.yaml:103-109 (auto modes only)",
    ),
    ParamDef(name="MPC_XY_P", default=0.95, unit="1/s", lo=0.0, hi=2.0, source=f"{_GAIN}:15-20"),
    ParamDef(name="MPC_XY_VEL_P_ACC", default=1.8, unit="1/s", lo=1.2, hi=5.0, source=f"{_GAIN}:35-40"),
    ParamDef(name="MPC_XY_VEL_I_ACC", default=0.4, unit="1/s^2", lo=0.0, hi=60.0, source=f"{_GAIN}:55-62"),
    ParamDef(name="MPC_XY_VEL_D_ACC", default=0.2, unit="-", lo=0.1, hi=2.0, source=f"{_GAIN}:77-82"),
    ParamDef(name="MPC_TILTMAX_AIR", default=45.0, unit="deg", lo=20.0, hi=89.0, source=f"{_LIM}:48-55"),
    ParamDef(
        name="MPC_VELD_LP",
        default=5.0,
        unit="Hz",
        lo=0.0,
        hi=10.0,
        source="src/modules/mc_pos_control/multicopter_position_control_params.yaml:68-73",
    ),
    ParamDef(
        name="MC_ROLL_P",
        default=6.5,
        unit="1/s",
        lo=0.0,
        hi=12.0,
        source="src/modules/mc_att_control/mc_att_control_params.c:54",
    ),
)

#: Modes whose setpoints come from PX4's own (jerk-limited) flight tasks, capped at MPC_ACC_HOR.
AUTO_MODES = frozenset({"AUTO.LOITER", "AUTO.TAKEOFF", "AUTO.LAND", "POSCTL.ORBIT"})


@dataclass(frozen=True, slots=True, kw_only=True)
class Px4McState:
    vel_int: Vec2 = (0.0, 0.0)
    accel_est: Vec2 = (0.0, 0.0)
    vel_prev: Vec2 | None = None
    accel_actual: Vec2 = (0.0, 0.0)


def constrain_xy(v0: Vec2, v1: Vec2, max_norm: float) -> Vec2:
    """``ControlMath::constrainXY``: ``v0 + v1`` limited to ``max_norm``, shortening ``v1`` first."""
    sx, sy = v0[0] + v1[0], v0[1] + v1[1]
    if math.hypot(sx, sy) <= max_norm:
        return sx, sy
    n0 = math.hypot(*v0)
    if n0 >= max_norm:
        return limit_norm(v0[0], v0[1], max_norm)
    # |v0 + s v1| = max_norm for s in [0, 1]
    a = v1[0] ** 2 + v1[1] ** 2
    b = 2.0 * (v0[0] * v1[0] + v0[1] * v1[1])
    c = n0 * n0 - max_norm * max_norm
    s = (-b + math.sqrt(max(b * b - 4.0 * a * c, 0.0))) / (2.0 * a) if a > 0.0 else 0.0
    return v0[0] + s * v1[0], v0[1] + s * v1[1]


def respond(inp: ResponseInput, ctrl: Any | None, /) -> ResponseOutput:
    st: Px4McState = (
        ctrl
        if isinstance(ctrl, Px4McState)
        else Px4McState(accel_actual=(inp.state.accel_ned_mps2[0], inp.state.accel_ned_mps2[1]))
    )
    sp = target_of(inp.guidance, inp.state)
    if sp is None:
        return ResponseOutput(accel_ned_mps2=command_accel(inp.state, inp.guidance, inp.cfg), ctrl=None)
    prm, dt = inp.params, inp.dt_s
    kp, kv = prm["MPC_XY_P"], prm["MPC_XY_VEL_P_ACC"]
    ki, kd = prm["MPC_XY_VEL_I_ACC"], prm["MPC_XY_VEL_D_ACC"]
    n, e, _ = inp.state.position_ned_m
    vn, ve, _ = inp.state.velocity_ned_mps

    # velocity-derivative estimate, low-passed at MPC_VELD_LP (the D term's input)
    an_est, ae_est = st.accel_est
    if st.vel_prev is not None:
        f_hz = prm["MPC_VELD_LP"]
        alpha = dt / (dt + 1.0 / (2.0 * math.pi * f_hz)) if f_hz > 0.0 else 1.0
        an_est += alpha * ((vn - st.vel_prev[0]) / dt - an_est)
        ae_est += alpha * ((ve - st.vel_prev[1]) / dt - ae_est)

    a_max = GRAVITY_MPS2 * math.tan(math.radians(prm["MPC_TILTMAX_AIR"]))
    if inp.mode in AUTO_MODES:
        a_max = min(a_max, prm["MPC_ACC_HOR"])
    vel_int = st.vel_int
    if sp.position_ne_m is None and sp.velocity_ne_mps is None:
        # horizontal velocity not controlled: integrators reset, only the acceleration setpoint acts
        vel_int = (0.0, 0.0)
        a_sat = limit_norm(*(sp.accel_ne_mps2 or (0.0, 0.0)), a_max)
    else:
        corr = (0.0, 0.0)
        if sp.position_ne_m is not None:
            corr = (kp * (sp.position_ne_m[0] - n), kp * (sp.position_ne_m[1] - e))
        ff = sp.velocity_ne_mps or (0.0, 0.0)
        vsn, vse = constrain_xy(corr, ff, prm["MPC_XY_VEL_MAX"])
        en, ee = vsn - vn, vse - ve
        un = kv * en + vel_int[0] - kd * an_est
        ue = kv * ee + vel_int[1] - kd * ae_est
        if sp.accel_ne_mps2 is not None:
            un, ue = un + sp.accel_ne_mps2[0], ue + sp.accel_ne_mps2[1]
        a_sat = limit_norm(un, ue, a_max)
        arw = 2.0 / kv
        en_lim, ee_lim = en - arw * (un - a_sat[0]), ee - arw * (ue - a_sat[1])
        vel_int = (vel_int[0] + ki * en_lim * dt, vel_int[1] + ki * ee_lim * dt)

    roll_p = prm["MC_ROLL_P"]
    a_act = tilt_lag(st.accel_actual, a_sat, 1.0 / roll_p if roll_p > 0.0 else 0.0, dt)
    new = Px4McState(vel_int=vel_int, accel_est=(an_est, ae_est), vel_prev=(vn, ve), accel_actual=a_act)
    return ResponseOutput(
        accel_ned_mps2=(a_act[0], a_act[1], vertical_accel_mps2(inp.guidance, inp.state, inp.cfg)), ctrl=new
    )
