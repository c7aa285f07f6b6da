"""Pieces both fixed-wing autopilot models share: roll response, coordinated turn, a first-order TECS, wind triangle.

Frames: local NED; 2-vectors are ``(north, east)``. A positive lateral acceleration / roll is to the right
(clockwise seen from above), as in PX4 (``FwLateralLongitudinalControl``) and ArduPlane (``AP_L1_Control``).

- **Coordinated turn**: a bank ``phi`` gives a lateral acceleration ``g tan(phi)`` normal to the air velocity
  (PX4 ``mapLateralAccelerationToRollAngle``: ``atan(a / g)``; ArduPlane ``AP_L1_Control::nav_roll_cd``).
- **Roll response**: the attitude controller is modelled as a first-order lag from the roll setpoint to the roll,
  time constant PX4 ``FW_R_TC`` / ArduPlane ``RLL2SRV_TCONST`` (both document the parameter as exactly that:
  "time constant from demanded to achieved roll angle").
- **TECS** is not modelled as an energy controller: the airspeed follows its setpoint with a first-order response
  (time constant ``speed_tc_s``) and the altitude with a climb-rate-limited first-order loop. It holds altitude
  and airspeed, which is all the service relies on; pitch/throttle coupling, energy balance and underspeed
  protection are not modelled.
- The airframe's own limits (the simulator's ``VehicleLimits``: ``r_min``, the lateral acceleration box) cap the
  bank further, so the reported roll is the one the vehicle flies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl_bridge.vehicle import GRAVITY_MPS2, VehicleConfig, VehicleState

__all__ = [
    "LongitudinalTarget",
    "airframe_bank_limit_rad",
    "compose_accel",
    "course_to_heading",
    "cross2",
    "longitudinal_accel",
    "roll_after",
    "roll_from_state",
    "wrap_pi",
]

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]


def wrap_pi(x: float) -> float:
    """``x`` wrapped into ``[-pi, pi)``."""
    return (x + math.pi) % (2.0 * math.pi) - math.pi


def cross2(a: Vec2, b: Vec2) -> float:
    """``a x b = a_n b_e - a_e b_n`` (PX4 ``Vector2f::cross``; ArduPilot ``Vector2f::operator%``)."""
    return a[0] * b[1] - a[1] * b[0]


def airframe_bank_limit_rad(state: VehicleState, cfg: VehicleConfig, autopilot_limit_rad: float) -> float:
    """The bank the autopilot may use: its own roll limit, capped by what the airframe can turn at this speed."""
    lim = cfg.limits
    speed = max(state.airspeed_mps, 1.0)
    a_lat = lim.accel_lat_max_mps2
    if lim.r_min_m > 0.0:
        a_lat = min(a_lat, speed * speed / lim.r_min_m)
    return min(autopilot_limit_rad, math.atan(max(a_lat, 0.0) / GRAVITY_MPS2))


def roll_from_state(state: VehicleState) -> float:
    """The bank the vehicle is flying now (from its lateral acceleration): a controller's start value."""
    vn, ve, _ = state.velocity_air_ned_mps
    speed = math.hypot(vn, ve)
    if speed < 0.1:
        return 0.0
    an, ae, _ = state.accel_ned_mps2
    a_right = (vn * ae - ve * an) / speed
    return math.atan2(a_right, GRAVITY_MPS2)


def roll_after(roll_rad: float, roll_sp_rad: float, tau_s: float, dt_s: float) -> float:
    """First-order roll response over ``dt_s`` (exact discretisation of ``tau roll' = roll_sp - roll``)."""
    if tau_s <= 0.0:
        return roll_sp_rad
    k = 1.0 - math.exp(-dt_s / tau_s)
    return roll_rad + (roll_sp_rad - roll_rad) * k


@dataclass(frozen=True, slots=True, kw_only=True)
class LongitudinalTarget:
    """What TECS is asked to hold: an airspeed and either an altitude (``down_m``) or a climb rate."""

    airspeed_mps: float
    down_m: float | None = None
    v_down_mps: float | None = None


def longitudinal_accel(
    state: VehicleState,
    cfg: VehicleConfig,
    target: LongitudinalTarget,
    *,
    speed_tc_s: float,
    alt_tc_s: float,
    climb_max_mps: float,
    sink_max_mps: float,
) -> tuple[float, float]:
    """(along-track, down) acceleration, m/s^2, of the first-order TECS stand-in.

    The airspeed setpoint is constrained to the airframe's speed range (PX4 TECS and ArduPlane both constrain it to
    their min/max airspeed parameters, which the simulator's limits stand for).
    """
    lim = cfg.limits
    v_sp = min(max(target.airspeed_mps, lim.v_min_mps), lim.v_max_mps)
    a_along = (v_sp - state.airspeed_mps) / max(speed_tc_s, 1e-3)
    climb = min(climb_max_mps, cfg.climb_rate_mps)
    sink = min(sink_max_mps, cfg.sink_rate_mps)
    d = state.position_ned_m[2]
    vd = state.velocity_air_ned_mps[2]
    if target.down_m is not None:
        vd_cmd = (target.down_m - d) / max(alt_tc_s, 1e-3)
    elif target.v_down_mps is not None:
        vd_cmd = target.v_down_mps
    else:
        vd_cmd = 0.0
    vd_cmd = min(max(vd_cmd, -climb), sink)
    # the flight-path loop (pitch) is fast compared with the altitude time constant: 0.5 s
    a_down = (vd_cmd - vd) / 0.5
    return a_along, a_down


def compose_accel(state: VehicleState, a_along_mps2: float, a_right_mps2: float, a_down_mps2: float) -> Vec3:
    """NED acceleration from along-track / right-of-track components of the air velocity (and down)."""
    vn, ve, _ = state.velocity_air_ned_mps
    speed = math.hypot(vn, ve)
    if speed < 0.1:
        c, s = math.cos(state.yaw_rad), math.sin(state.yaw_rad)
    else:
        c, s = vn / speed, ve / speed
    return (a_along_mps2 * c - a_right_mps2 * s, a_along_mps2 * s + a_right_mps2 * c, a_down_mps2)


def course_to_heading(course_rad: float, wind_ne_mps: Vec2, airspeed_mps: float) -> float:
    """Air-relative heading whose wind triangle gives the ground course ``course_rad``.

    PX4 ``CourseToAirspeedRefMapper::mapCourseSetpointToHeadingSetpoint`` (src/lib/npfg/CourseToAirspeedRefMapper.cpp
    @2cce95f:38, the wind triangle ``solveWindTriangle``): the air velocity's component across the course cancels
    the wind's; if the wind is too strong, head into it across the course. Not modelled: its minimum ground speed
    (``refAirVelocity``, which sets the reference only when ``min_ground_speed > wind_dot_bearing``).
    """
    bn, be = math.cos(course_rad), math.sin(course_rad)
    w_cross = cross2(wind_ne_mps, (bn, be))  # wind across the course (to the left of it, positive)
    if airspeed_mps < 0.1:
        return course_rad
    ratio = max(-1.0, min(1.0, w_cross / airspeed_mps))
    # air velocity = a_along * b + a_cross * n_left, with a_cross = -w_cross
    return wrap_pi(course_rad + math.asin(ratio))
