"""ArduCopter GUIDED position control: AC_PosControl's kinematic shaping, then its P / PID loops.

What ArduCopter does with a SET_POSITION_TARGET_LOCAL_NED in GUIDED (sources: ArduPilot/ardupilot, stored
versions; function names are stable across the 4.5-4.7 series). Lines are given where they were counted in a
stored version; ``mode_guided.cpp``, ``AC_PosControl.cpp`` and ``Parameters.cpp`` are cited by function only
(their functions sit 900+ lines in, not counted here), and the stored ``AC_AttitudeControl.cpp`` (@00f51f6)
predates ``INPUT_TC``:

- ``ArduCopter/mode_guided.cpp`` ``ModeGuided::posvelaccel_control_run`` passes the target to
  ``pos_control->input_pos_vel_accel_xy(guided_pos_target, guided_vel_target, guided_accel_target, false)``
  (velocity-only targets go to ``input_vel_accel_xy`` and the position error is cleared with
  ``stop_pos_xy_stabilisation``); the guided speed/acceleration are ``WPNAV_SPEED`` / ``WPNAV_ACCEL``
  (``set_max_speed_accel_xy(wp_nav->get_default_speed_xy(), wp_nav->get_wp_acceleration())``). A target older
  than ``GUID_TIMEOUT`` loses its velocity and acceleration (handled in :mod:`sitl_bridge.autopilot`).
- ``AC_PosControl::input_pos_vel_accel_xy`` (``libraries/AC_AttitudeControl/AC_PosControl.cpp``): the *target*
  (``_pos_target``, ``_vel_desired``, ``_accel_desired``) is first moved on by its own acceleration
  (``update_pos_vel_accel_xy``), then its acceleration is shaped towards the input by ``shape_pos_vel_accel_xy``,
  and the *input* position/velocity is moved on too (``update_pos_vel_accel_xy(pos, vel, accel, dt)``): between two
  MAVLink setpoints ArduCopter extrapolates the last one along its velocity and acceleration.
- ``shape_pos_vel_accel_xy`` (``libraries/AP_Math/control.cpp:346-412`` @00b6cbb): ``k_v = jerk_max / accel_max``
  (``:358``); a velocity correction ``sqrt_controller(pos_error_length, k_v, accel_max, dt)`` (``:372``) limited to
  ``vel_max`` is added to the input velocity (with ``limit_total = false`` only the correction is limited, not the
  total, ``:381-394``); the acceleration demand ``(vel_target - vel) * k_v`` (``:397``) is limited to ``accel_max``
  (``limit_accel_corner_xy``, ``:400``, defined at ``:481``: braking first), the input acceleration added, and the
  result approached at no more than ``jerk_max`` (``shape_accel_xy``, ``:411``, defined at ``:138``).
  ``sqrt_controller`` (``:544``) is linear (``p * error``) within ``accel / p^2`` of the target (``:561``) and
  ``sqrt(2 a (|e| - d/2))`` beyond (``:564``). That stored version also adds ``sqrt_controller_accel(...) / k_v``
  to the correction (``:375-378``, a closing-rate bias); the model here does not.
- ``AC_PosControl::update_xy_controller``: ``vel = vel_desired + sqrt_controller(pos_target - pos, PSC_POSXY_P,
  accel_max)``; ``accel = accel_desired + PID(vel - measured)`` with ``PSC_VELXY_P/I/D``; limited to the lean angle
  ``ANGLE_MAX`` (``accel = g tan(angle)``). The attitude controller follows the lean angle with the input time
  constant ``ATC_INPUT_TC``.
- Defaults: ``WPNAV_SPEED`` 1000 cm/s (``libraries/AC_WPNav/AC_WPNav.h:17`` ``WPNAV_WP_SPEED 1000.0f``),
  ``WPNAV_ACCEL`` 250 cm/s/s (``AC_WPNav.h:16`` ``WPNAV_ACCELERATION 250.0f``), ``PSC_JERK_XY`` 5 m/s^3
  (``libraries/AC_AttitudeControl/AC_PosControl.h:21`` ``POSCONTROL_JERK_XY 5.0f``), ``PSC_POSXY_P`` 1.0,
  ``PSC_VELXY_P`` 2.0, ``PSC_VELXY_I`` 1.0, ``PSC_VELXY_D`` 0.5 (``AC_PosControl.h`` ``POSCONTROL_POS_XY_P``,
  ``POSCONTROL_VEL_XY_P/I/D``), ``ANGLE_MAX`` 3000 cdeg, ``ATC_INPUT_TC`` 0.15 s. Those line numbers are the
  4.x headers' (copies found by their text; no commit recorded): the stored ArduPilot/ardupilot versions are
  older (``AC_WPNav.h`` @04d7dee: ``WPNAV_ACCELERATION 100.0f`` at ``:14``, ``WPNAV_WP_SPEED 500.0f`` at ``:17``;
  ``AC_PosControl.h`` @02775e8 has no jerk limit), and current master has moved them (``AC_WPNav.h:15``
  ``WPNAV_ACCELERATION_MS 2.5``, ``AC_WPNav.cpp:7`` ``WPNAV_WP_SPEED_CMS 1000.0f``).

What this means for the service: the shaped target leaves the vehicle's state with at most ``WPNAV_ACCEL`` and
``PSC_JERK_XY``, so a setpoint stream that starts at speed, or asks for more than ``WPNAV_SPEED`` of *correction*,
is caught up with only after seconds (ArduPilot SITL, ENVIRONMENT.md: a step from hover to 5 m/s lags 6.5 m and
overshoots to 7.7 m/s); consistent position, velocity and acceleration are tracked closely. ``WPNAV_SPEED`` does
*not* cap a streamed velocity (only the correction): a plan faster than WPNAV_SPEED falls behind because the SITL
quad's drag tops it out at 11.5 m/s at ANGLE_MAX (:data:`sitl_bridge.vehicle.SITL_COPTER_DRAG`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from sitl_bridge._mc_common import limit_norm, target_of, tilt_lag, vertical_accel_mps2
from sitl_bridge._response import ParamDef, ResponseInput, ResponseOutput
from sitl_bridge.vehicle import GRAVITY_MPS2, Setpoint, command_accel

__all__ = ["PARAMS", "ArduCopterState", "respond", "shape_pos_vel_accel_xy", "sqrt_controller"]

Vec2 = tuple[float, float]

_PSC = "libraries/AC_AttitudeControl/AC_PosControl.h"
PARAMS: tuple[ParamDef, ...] = (
    ParamDef(
        name="WPNAV_SPEED",
        default=1000.0,
        unit="cm/s",
        lo=20.0,
        hi=2000.0,
        source="libraries/AC_WPNav/AC_WPNav.h:17 WPNAV_WP_SPEED (4.x)",
    ),
    ParamDef(
        name="WPNAV_ACCEL",
        default=250.0,
        unit="cm/s/s",
        lo=50.0,
        hi=500.0,
        source="libraries/AC_WPNav/AC_WPNav.h:16 WPNAV_ACCELERATION (4.x)",
    ),
    ParamDef(name="PSC_JERK_XY", default=5.0, unit="m/s/s/s", lo=1.0, hi=20.0, source=f"{_PSC}:21 POSCONTROL_JERK_XY"),
    ParamDef(name="PSC_POSXY_P", default=1.0, unit="1/s", lo=0.5, hi=2.0, source=f"{_PSC} POSCONTROL_POS_XY_P"),
    ParamDef(name="PSC_VELXY_P", default=2.0, unit="1/s", lo=0.1, hi=6.0, source=f"{_PSC} POSCONTROL_VEL_XY_P"),
    ParamDef(name="PSC_VELXY_I", default=1.0, unit="1/s^2", lo=0.02, hi=1.0, source=f"{_PSC} POSCONTROL_VEL_XY_I"),
    ParamDef(name="PSC_VELXY_D", default=0.5, unit="-", lo=0.0, hi=1.0, source=f"{_PSC} POSCONTROL_VEL_XY_D"),
    ParamDef(
        name="ANGLE_MAX",
        default=3000.0,
        unit="cdeg",
        lo=1000.0,
        hi=8000.0,
        source="ArduCopter/Parameters.cpp ANGLE_MAX (DEFAULT_ANGLE_MAX 3000)",
    ),
    ParamDef(
        name="ATC_INPUT_TC",
        default=0.15,
        unit="s",
        lo=0.0,
        hi=1.0,
        source="libraries/AC_AttitudeControl/AC_AttitudeControl.cpp _INPUT_TC",
    ),
)


@dataclass(frozen=True, slots=True, kw_only=True)
class ArduCopterState:
    """The shaped target and the loops' memory, local NED (north, east), SI units."""

    pos_t: Vec2
    vel_t: Vec2
    acc_t: Vec2
    #: The input as last received and extrapolated since (``None``: not started).
    input_sp: Setpoint | None = None
    pos_in: Vec2 | None = None
    vel_in: Vec2 = (0.0, 0.0)
    vel_int: Vec2 = (0.0, 0.0)
    vel_err_prev: Vec2 | None = None
    accel_actual: Vec2 = (0.0, 0.0)


def sqrt_controller(error: float, p: float, second_ord_lim: float, dt: float) -> float:
    """``sqrt_controller`` of AP_Math/control.cpp (``:544`` @00b6cbb): linear near zero, square root (constant
    deceleration) beyond."""
    if second_ord_lim <= 0.0:
        rate = error * p
    elif p == 0.0:
        rate = math.copysign(math.sqrt(2.0 * second_ord_lim * abs(error)), error)
    else:
        linear = second_ord_lim / (p * p)
        if abs(error) > linear:
            rate = math.copysign(math.sqrt(2.0 * second_ord_lim * (abs(error) - linear / 2.0)), error)
        else:
            rate = error * p
    if dt > 0.0:
        rate = max(-abs(error) / dt, min(abs(error) / dt, rate))
    return rate


def _sqrt_vec(err: Vec2, p: float, lim: float, dt: float) -> Vec2:
    n = math.hypot(*err)
    if n <= 0.0:
        return (0.0, 0.0)
    k = sqrt_controller(n, p, lim, dt) / n
    return err[0] * k, err[1] * k


def _limit_accel_corner(vel: Vec2, acc: Vec2, a_max: float) -> Vec2:
    """``limit_accel_corner_xy``: braking along the velocity first, then cross-track with what is left."""
    speed = math.hypot(*vel)
    if speed <= 0.0:
        return limit_norm(acc[0], acc[1], a_max)
    acc = limit_norm(acc[0], acc[1], 2.0 * a_max)
    un, ue = vel[0] / speed, vel[1] / speed
    along = acc[0] * un + acc[1] * ue
    cn, ce = acc[0] - along * un, acc[1] - along * ue
    if along > 0.0:
        cn, ce = limit_norm(cn, ce, a_max)
        along = min(along, math.sqrt(max(a_max * a_max - (cn * cn + ce * ce), 0.0)))
    else:
        along = max(along, -a_max)
        cn, ce = limit_norm(cn, ce, math.sqrt(max(a_max * a_max - along * along, 0.0)))
    return cn + along * un, ce + along * ue


def shape_pos_vel_accel_xy(
    pos_in: Vec2,
    vel_in: Vec2,
    acc_in: Vec2,
    pos: Vec2,
    vel: Vec2,
    acc: Vec2,
    vel_max: float,
    acc_max: float,
    jerk_max: float,
    dt: float,
    limit_total: bool,
) -> Vec2:
    """The new shaped acceleration (m/s^2) moving ``pos/vel/acc`` towards the input (AP_Math/control.cpp)."""
    k_v = jerk_max / acc_max
    corr = _sqrt_vec((pos_in[0] - pos[0], pos_in[1] - pos[1]), k_v, acc_max, dt)
    if vel_max > 0.0:
        corr = limit_norm(corr[0], corr[1], vel_max)
    vtn, vte = vel_in[0] + corr[0], vel_in[1] + corr[1]
    if limit_total and vel_max > 0.0:
        vtn, vte = limit_norm(vtn, vte, vel_max)
    atn, ate = _limit_accel_corner(vel, ((vtn - vel[0]) * k_v, (vte - vel[1]) * k_v), acc_max)
    atn, ate = atn + acc_in[0], ate + acc_in[1]
    if limit_total:
        atn, ate = limit_norm(atn, ate, acc_max)
    dn, de = limit_norm(atn - acc[0], ate - acc[1], jerk_max * dt)
    return acc[0] + dn, acc[1] + de


def _advance(pos: Vec2, vel: Vec2, acc: Vec2, dt: float) -> tuple[Vec2, Vec2]:
    return (
        (pos[0] + vel[0] * dt + 0.5 * acc[0] * dt * dt, pos[1] + vel[1] * dt + 0.5 * acc[1] * dt * dt),
        (vel[0] + acc[0] * dt, vel[1] + acc[1] * dt),
    )


def respond(inp: ResponseInput, ctrl: Any | None, /) -> ResponseOutput:
    s = inp.state
    p_now = (s.position_ned_m[0], s.position_ned_m[1])
    v_now = (s.velocity_ned_mps[0], s.velocity_ned_mps[1])
    st: ArduCopterState = (
        ctrl
        if isinstance(ctrl, ArduCopterState)
        else ArduCopterState(
            pos_t=p_now,
            vel_t=v_now,
            acc_t=(s.accel_ned_mps2[0], s.accel_ned_mps2[1]),
            accel_actual=(s.accel_ned_mps2[0], s.accel_ned_mps2[1]),
        )
    )
    sp = target_of(inp.guidance, s)
    if sp is None:
        return ResponseOutput(accel_ned_mps2=command_accel(s, inp.guidance, inp.cfg), ctrl=None)
    prm, dt = inp.params, inp.dt_s
    v_max = prm["WPNAV_SPEED"] * 0.01
    a_max = prm["WPNAV_ACCEL"] * 0.01
    jerk = prm["PSC_JERK_XY"]

    # the input: a new MAVLink target replaces it; otherwise it is extrapolated along its velocity/acceleration
    acc_in = sp.accel_ne_mps2 or (0.0, 0.0)
    if sp is not st.input_sp or st.pos_in is None:
        pos_in = sp.position_ne_m if sp.position_ne_m is not None else p_now
        vel_in = sp.velocity_ne_mps or (0.0, 0.0)
    else:
        pos_in, vel_in = st.pos_in, st.vel_in
    pos_only = sp.velocity_ne_mps is None and sp.accel_ne_mps2 is None
    vel_only = sp.position_ne_m is None

    # 1. the target moves on by its own acceleration, then is shaped towards the input
    pos_t, vel_t = _advance(st.pos_t, st.vel_t, st.acc_t, dt)
    if vel_only:
        # input_vel_accel_xy: shape the velocity only; the position error is cleared
        k_v = jerk / a_max
        dvn, dve = _sqrt_vec((vel_in[0] - vel_t[0], vel_in[1] - vel_t[1]), k_v, jerk, dt)
        atn, ate = _limit_accel_corner(vel_t, (dvn, dve), a_max)
        atn, ate = atn + acc_in[0], ate + acc_in[1]
        dn, de = limit_norm(atn - st.acc_t[0], ate - st.acc_t[1], jerk * dt)
        acc_t = (st.acc_t[0] + dn, st.acc_t[1] + de)
        pos_t = p_now
    else:
        # a position-only target is a waypoint: flown at up to WPNAV_SPEED in all (limit_total)
        acc_t = shape_pos_vel_accel_xy(
            pos_in, vel_in, acc_in, pos_t, vel_t, st.acc_t, v_max, a_max, jerk, dt, limit_total=pos_only
        )
    pos_in, vel_in = _advance(pos_in, vel_in, acc_in, dt)

    # 2. update_xy_controller: P on position, PID on velocity, lean-angle limit
    corr = _sqrt_vec((pos_t[0] - p_now[0], pos_t[1] - p_now[1]), prm["PSC_POSXY_P"], a_max, dt)
    en, ee = vel_t[0] + corr[0] - v_now[0], vel_t[1] + corr[1] - v_now[1]
    d_n = d_e = 0.0
    if st.vel_err_prev is not None:
        d_n, d_e = (en - st.vel_err_prev[0]) / dt, (ee - st.vel_err_prev[1]) / dt
    kp, ki, kd = prm["PSC_VELXY_P"], prm["PSC_VELXY_I"], prm["PSC_VELXY_D"]
    vel_int = limit_norm(st.vel_int[0] + ki * en * dt, st.vel_int[1] + ki * ee * dt, 10.0)  # PSC_VELXY_IMAX 1000
    un = acc_t[0] + kp * en + vel_int[0] + kd * d_n
    ue = acc_t[1] + kp * ee + vel_int[1] + kd * d_e
    lean_max = GRAVITY_MPS2 * math.tan(math.radians(prm["ANGLE_MAX"] * 0.01))
    a_cmd = limit_norm(un, ue, lean_max)
    a_act = tilt_lag(st.accel_actual, a_cmd, prm["ATC_INPUT_TC"], dt)
    new = ArduCopterState(
        pos_t=pos_t,
        vel_t=vel_t,
        acc_t=acc_t,
        input_sp=sp,
        pos_in=pos_in,
        vel_in=vel_in,
        vel_int=vel_int,
        vel_err_prev=(en, ee),
        accel_actual=a_act,
    )
    return ResponseOutput(accel_ned_mps2=(a_act[0], a_act[1], vertical_accel_mps2(inp.guidance, s, inp.cfg)), ctrl=new)
