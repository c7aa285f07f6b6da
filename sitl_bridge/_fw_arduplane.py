"""ArduPlane GUIDED (and its LOITER/take-off) for the commands a companion can use: how ArduPlane really flies them.

Source read: ArduPilot/ardupilot master (stored commits named below). Each behaviour is cited by file, function
and a quoted line that can be searched for once the lines have moved; ``:LINE`` where it was counted at the
commit named (``mode_guided.cpp``, ``GCS_MAVLink_Plane.cpp``; the others not yet).

**What GUIDED takes** (``ArduPlane/GCS_MAVLink_Plane.cpp`` @000a54e):

- ``handle_set_position_target_local_ned`` (:1069): ``if (packet.coordinate_frame != MAV_FRAME_LOCAL_OFFSET_NED)
  return;`` (:1081) then ``// just do altitude for now`` (:1085); ``handle_set_position_target_global_int``
  (:1091): only the altitude (``handle_change_alt_request`` :1125, defined :473). The simulator's autopilot core
  does this already.
- ``handle_command_int_do_reposition`` (:550): the guided point (``set_guided_WP`` :594), ``target_heading_type =
  GUIDED_HEADING_NONE`` (:586: a DO_REPOSITION ends heading mode), ``param3 > 0`` (:597): the loiter radius
  (``set_radius_and_direction`` :598; direction from param4 != 0 = counter-clockwise, :561; this simulator also
  takes a negative param3 as counter-clockwise, as its earlier versions did).
- ``handle_command_int_guided_slew_commands`` (:626): ``MAV_CMD_GUIDED_CHANGE_SPEED`` (43000, :629: only in
  GUIDED, else FAILED, :631; ``param1`` must be SPEED_TYPE_AIRSPEED (0), else DENIED, :636; ``param2`` outside
  AIRSPEED_MIN..MAX is FAILED,
  ``mode_guided.cpp: handle_change_airspeed`` @04d54d3:123, the check :126; ``param3`` the slew acceleration, 0 =
  at once),
  ``MAV_CMD_GUIDED_CHANGE_ALTITUDE`` (43001, :646: z of -1 or 0 DENIED, :653; ``param3`` the climb rate, 0 = as
  fast as TECS allows), ``MAV_CMD_GUIDED_CHANGE_HEADING`` (43002, :679: ``param2`` in [0, 360) else DENIED, :687;
  ``param1`` HEADING_TYPE_COURSE_OVER_GROUND 0 / HEADING 1 / DEFAULT 2 = cancel, :703; ``target_heading_accel_limit
  = MAX(packet.param3, 0.05f)`` :714; ``guidedHeading.reset_I()`` :711). Nothing times a heading out.
- ``handle_set_attitude_target`` (:1001): only in GUIDED; roll / pitch from the quaternion, thrust as throttle %,
  each stamped ``last_forced_rpy_ms`` / ``last_forced_throttle_ms`` (:1043, :1065).
- ``ArduPlane/mode.cpp: Mode::enter`` (@0161f7b:25): every mode change clears them all
  (``last_forced_rpy_ms.zero()`` :50, ``target_heading_type = GUIDED_HEADING_NONE`` :55, ``target_airspeed_cm =
  -1`` :56, and the altitude target: ``target_alt = -1`` :57 in that stored tree; ``target_alt_time_ms = 0``, as
  quoted here before, is not in it).

**What GUIDED flies** (``ArduPlane/mode_guided.cpp`` @04d54d3, ``ModeGuided::update`` :30), in this order:

1. a forced roll younger than 3 s (``millis() - plane.guided_state.last_forced_rpy_ms.x < 3000`` :41):
   ``nav_roll_cd = constrain(forced, -roll_limit_cd, roll_limit_cd)`` (:42); the same for pitch and (if
   ``throttle_cruise > 1`` :90) throttle. Older than 3 s: back to the loiter below;
2. a heading target (type COG or HEADING): ``error = wrap_PI(target_heading - course)`` (:58), ``bank_limit =
   MIN(degrees(atanf(target_heading_accel_limit/GRAVITY_MSS)) * 1e2f, roll_limit_cd)`` (:61), ``nav_roll_cd =
   constrain(g2.guidedHeading.update_error(error, delta), -bank_limit, bank_limit)`` (:65, :70): a P loop on the
   course error with the AC_PID ``GUIDED_`` gains (``Parameters.h``: ``AC_PID guidedHeading{5000.0, 0.0, 0.0, 0, 10.0,
   5.0, 5.0, 5.0, 0.0}``: P 5000 cd/rad, error filter 5 Hz);
3. else ``calc_nav_roll()`` (:75): the L1 loiter round the guided point (``ModeGuided::navigate`` :104:
   ``plane.update_loiter(active_radius_m)`` :106; radius 0 = ``WP_LOITER_RAD``, ``active_radius_m = 0`` :24;
   ``_enter`` :4: the guided point is where the plane is when GUIDED is entered).
   ``libraries/AP_L1_Control/AP_L1_Control.cpp`` @002d3f0: ``update_loiter`` (:333) is ported whole (capture vs
   circle tracking, ``Kx = omega^2`` :343, ``Kv = 2 damping omega`` :344, ``K_L1 = 4 damping^2`` :347,
   ``_L1_dist = 0.3183099f * _L1_damping * _L1_period * groundSpeed`` :369, centripetal term
   ``velTangent^2 / MAX(0.5 radius, radius + xtrackErrCirc)``), the radius scaled by ``loiter_radius()`` (:138,
   called at :339): ``radius * eas2tas_sq`` (:158; ISA density at the altitude AMSL; the loiter bank limit is unset
   in GUIDED); ``nav_roll_cd = atan(latAccDem / g)`` (``nav_roll_cd`` :79).

Pitch and throttle otherwise come from TECS (``calc_nav_pitch``, ``calc_throttle``), holding the guided altitude
and ``AIRSPEED_CRUISE`` (or CHANGE_SPEED's target). The roll follows ``nav_roll`` with ``RLL2SRV_TCONST``
(``libraries/APM_Control/AP_RollController.cpp`` @00199d1:33: ``AP_GROUPINFO("TCONST", 0, AP_RollController,
gains.tau, 0.5f)``, the group prefix making it RLL2SRV_TCONST; :28 "Time constant in seconds from demanded to
achieved roll angle"; the ``"2SRV_TCONST"`` spelling quoted here before is not in the stored source).

**Parameters** (defaults): NAVL1_PERIOD 17 s (the stored AP_L1_Control.cpp @002d3f0:15 still has
``AP_GROUPINFO("PERIOD", 0, AP_L1_Control, _L1_period, 20)``: 17 is current ArduPlane's, not checked here; longer
for an airframe that cannot bank 45 deg, see :func:`vehicle_param_defaults`), NAVL1_DAMPING 0.75 (:23), GUIDED_P
5000, GUIDED_I 0, GUIDED_IMAX 10, GUIDED_FLTE 5 Hz, RLL2SRV_TCONST 0.5 s, TECS_CLMB_MAX 5 m/s, TECS_SINK_MAX 5 m/s,
TECS_TIME_CONST 5 s, TRIM_THROTTLE 45 %, PTCH_LIM_MAX_DEG 20, PTCH_LIM_MIN_DEG -25. AIRSPEED_CRUISE,
AIRSPEED_MIN/MAX, ROLL_LIMIT_DEG and WP_LOITER_RAD are the airframe's (:mod:`sitl_bridge._limit_params`); the
model reads them from the parameter table.

Not modelled: TECS's energy balance (a first-order stand-in, :mod:`sitl_bridge._fw_common`; a forced throttle
acts through a crude thrust-excess model), ``update_load_factor``'s airspeed-dependent roll limit, the L1
``_prevent_indecision``, terrain, fences, the L1 waypoint controller (GUIDED only
loiters), HEADING_TYPE_HEADING differs from COG only by the wind (heading = air-relative course).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Literal

from pymavlink.dialects.v20 import common as mavlink

from sitl_bridge import _ideal
from sitl_bridge._fw_common import (
    LongitudinalTarget,
    airframe_bank_limit_rad,
    compose_accel,
    cross2,
    longitudinal_accel,
    roll_after,
    roll_from_state,
    wrap_pi,
)
from sitl_bridge._response import ParamDef, ResponseInput, ResponseOutput
from sitl_bridge.vehicle import GRAVITY_MPS2, Circle, Launch, VehicleConfig

__all__ = [
    "ATTITUDE_HOLD_S",
    "PARAMS",
    "ArduPlaneCtrl",
    "ArduPlaneGuided",
    "GuidedCommands",
    "change_altitude",
    "change_heading",
    "change_speed",
    "eas2tas",
    "l1_loiter_lat_accel",
    "loiter_radius_m",
    "on_attitude_target",
    "respond",
    "vehicle_param_defaults",
]

Vec2 = tuple[float, float]
#: A SET_ATTITUDE_TARGET axis is flown this long after it arrives (mode_guided.cpp @04d54d3:41: ``< 3000`` ms).
ATTITUDE_HOLD_S = 3.0
_P = "ArduPlane/Parameters.cpp"
PARAMS: tuple[ParamDef, ...] = (
    ParamDef(
        name="NAVL1_PERIOD",
        default=17.0,
        unit="s",
        lo=1.0,
        hi=60.0,
        source="libraries/AP_L1_Control/AP_L1_Control.cpp PERIOD",
    ),
    ParamDef(
        name="NAVL1_DAMPING",
        default=0.75,
        unit="",
        lo=0.6,
        hi=1.0,
        source="libraries/AP_L1_Control/AP_L1_Control.cpp DAMPING",
    ),
    ParamDef(
        name="GUIDED_P",
        default=5000.0,
        unit="cdeg/rad",
        lo=0.0,
        hi=100000.0,
        source="ArduPlane/Parameters.h guidedHeading{5000.0, 0.0, 0.0, 0, 10.0, 5.0, 5.0, 5.0, 0.0}",
    ),
    ParamDef(name="GUIDED_I", default=0.0, unit="cdeg/rad/s", lo=0.0, hi=100000.0, source="ArduPlane/Parameters.h"),
    ParamDef(name="GUIDED_IMAX", default=10.0, unit="cdeg", lo=0.0, hi=9000.0, source="ArduPlane/Parameters.h"),
    ParamDef(name="GUIDED_FLTE", default=5.0, unit="Hz", lo=0.0, hi=100.0, source="ArduPlane/Parameters.h"),
    ParamDef(
        name="RLL2SRV_TCONST",
        default=0.5,
        unit="s",
        lo=0.4,
        hi=1.0,
        source="libraries/APM_Control/AP_RollController.cpp 2SRV_TCONST",
    ),
    ParamDef(
        name="TECS_CLMB_MAX", default=5.0, unit="m/s", lo=0.1, hi=20.0, source="libraries/AP_TECS/AP_TECS.cpp CLMB_MAX"
    ),
    ParamDef(
        name="TECS_SINK_MAX", default=5.0, unit="m/s", lo=0.0, hi=20.0, source="libraries/AP_TECS/AP_TECS.cpp SINK_MAX"
    ),
    ParamDef(
        name="TECS_TIME_CONST",
        default=5.0,
        unit="s",
        lo=3.0,
        hi=10.0,
        source="libraries/AP_TECS/AP_TECS.cpp TIME_CONST",
    ),
    ParamDef(name="TRIM_THROTTLE", default=45.0, unit="%", lo=0.0, hi=100.0, source=f"{_P} TRIM_THROTTLE"),
    ParamDef(name="PTCH_LIM_MAX_DEG", default=20.0, unit="deg", lo=0.0, hi=90.0, source=f"{_P} PTCH_LIM_MAX_DEG"),
    ParamDef(name="PTCH_LIM_MIN_DEG", default=-25.0, unit="deg", lo=-90.0, hi=0.0, source=f"{_P} PTCH_LIM_MIN_DEG"),
)

_ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
_DENIED = mavlink.MAV_RESULT_DENIED
_FAILED = mavlink.MAV_RESULT_FAILED


def vehicle_param_defaults(cfg: VehicleConfig) -> dict[str, float]:
    """Defaults that depend on the airframe: the L1 period.

    AIRSPEED_MIN/MAX/CRUISE, ROLL_LIMIT_DEG and WP_LOITER_RAD are the airframe's own and are served (and obeyed)
    by :mod:`sitl_bridge._limit_params`. An airframe that cannot bank to 45 deg at cruise (e.g. the thesis plane,
    r_min 500 m: 5.6 deg at 22 m/s) gets a longer L1 period, as the ArduPlane tuning guide asks of slow-turning
    aircraft: scaled so that L1's demand Kx e = (2 pi / period)^2 e keeps the same share of the acceleration the
    airframe has (this scaling is the simulator's, not ArduPilot's).
    """
    lim = cfg.limits
    cruise = cfg.cruise_speed_mps
    a_lat = lim.accel_lat_max_mps2
    if lim.r_min_m > 0.0:
        a_lat = min(a_lat, cruise * cruise / lim.r_min_m)
    ratio = math.tan(math.radians(45.0)) * GRAVITY_MPS2 / max(a_lat, 1e-3)
    period = 17.0 * math.sqrt(ratio) if ratio > 1.0 else 17.0
    return {"NAVL1_PERIOD": round(min(period, 60.0), 1)}


# ------------------------------------------------------------------------------------------ GUIDED commands


@dataclass(frozen=True, slots=True, kw_only=True)
class GuidedCommands:
    """``plane.guided_state``: what the companion set in GUIDED (times are simulation seconds)."""

    heading_type: Literal["none", "cog", "heading"] = "none"
    heading_rad: float = 0.0
    heading_accel_limit_mps2: float = 0.05
    heading_t_s: float = 0.0
    forced_roll_rad: float = 0.0
    forced_roll_t_s: float | None = None
    forced_pitch_rad: float = 0.0
    forced_pitch_t_s: float | None = None
    forced_throttle_pct: float = 0.0
    forced_throttle_t_s: float | None = None
    airspeed_mps: float | None = None
    airspeed_accel_mps2: float = 1000.0
    alt_down_m: float | None = None
    alt_rate_mps: float = 1000.0

    def forced_roll(self, now_s: float) -> float | None:
        t = self.forced_roll_t_s
        return self.forced_roll_rad if t is not None and now_s - t < ATTITUDE_HOLD_S else None

    def forced_pitch(self, now_s: float) -> float | None:
        t = self.forced_pitch_t_s
        return self.forced_pitch_rad if t is not None and now_s - t < ATTITUDE_HOLD_S else None

    def forced_throttle(self, now_s: float) -> float | None:
        t = self.forced_throttle_t_s
        return self.forced_throttle_pct if t is not None and now_s - t < ATTITUDE_HOLD_S else None


def _finite(*xs: float) -> bool:
    return all(isinstance(x, int | float) and math.isfinite(x) for x in xs)


def change_speed(
    cmds: GuidedCommands, *, in_guided: bool, params: Any, speed_type: float, airspeed_mps: float, accel_mps2: float
) -> tuple[int, GuidedCommands]:
    """MAV_CMD_GUIDED_CHANGE_SPEED (43000): (MAV_RESULT, new commands)."""
    if not in_guided:
        return _FAILED, cmds
    if not _finite(speed_type) or int(speed_type) != mavlink.SPEED_TYPE_AIRSPEED:
        return _DENIED, cmds
    if not _finite(airspeed_mps) or not params["AIRSPEED_MIN"] <= airspeed_mps <= params["AIRSPEED_MAX"]:
        return _FAILED, cmds
    accel = 1000.0 if not _finite(accel_mps2) or accel_mps2 == 0.0 else abs(accel_mps2)
    return _ACCEPTED, replace(cmds, airspeed_mps=float(airspeed_mps), airspeed_accel_mps2=accel)


def change_altitude(
    cmds: GuidedCommands, *, in_guided: bool, z_m: float, down_m: float, rate_mps: float
) -> tuple[int, GuidedCommands]:
    """MAV_CMD_GUIDED_CHANGE_ALTITUDE (43001); ``down_m`` is ``z_m`` converted by the caller in its frame."""
    if not in_guided:
        return _FAILED, cmds
    if not _finite(z_m, down_m) or z_m in (-1.0, 0.0):
        return _DENIED, cmds
    rate = 1000.0 if not _finite(rate_mps) or rate_mps == 0.0 else abs(rate_mps)
    return _ACCEPTED, replace(cmds, alt_down_m=float(down_m), alt_rate_mps=rate)


def change_heading(
    cmds: GuidedCommands,
    *,
    in_guided: bool,
    heading_type: float,
    heading_deg: float,
    accel_limit_mps2: float,
    now_s: float,
) -> tuple[int, GuidedCommands]:
    """MAV_CMD_GUIDED_CHANGE_HEADING (43002): param1 type, param2 degrees [0, 360), param3 accel limit."""
    if not in_guided:
        return _FAILED, cmds
    if not _finite(heading_deg) or not 0.0 <= heading_deg < 360.0:
        return _DENIED, cmds
    kind = int(heading_type) if _finite(heading_type) else -1
    if kind == mavlink.HEADING_TYPE_DEFAULT:
        return _ACCEPTED, replace(cmds, heading_type="none")
    if kind not in (mavlink.HEADING_TYPE_COURSE_OVER_GROUND, mavlink.HEADING_TYPE_HEADING):
        return _DENIED, cmds
    limit = max(accel_limit_mps2, 0.05) if _finite(accel_limit_mps2) else 0.05
    return _ACCEPTED, replace(
        cmds,
        heading_type="cog" if kind == mavlink.HEADING_TYPE_COURSE_OVER_GROUND else "heading",
        heading_rad=wrap_pi(math.radians(heading_deg)),
        heading_accel_limit_mps2=limit,
        heading_t_s=now_s,
    )


def on_attitude_target(
    cmds: GuidedCommands, *, in_guided: bool, type_mask: int, q: tuple[float, ...], thrust: float, now_s: float
) -> GuidedCommands:
    """SET_ATTITUDE_TARGET (ignored outside GUIDED): roll/pitch from ``q`` (w, x, y, z), thrust 0..1 as throttle."""
    if not in_guided or not _finite(*q, thrust):
        return cmds
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    used = (int(type_mask) ^ 0xFF) & 0b10000111  # as GCS_MAVLink_Plane: the mask inverted, q plus rates
    out = cmds
    if used & 0b10000001 or used == 0b10000000:
        out = replace(out, forced_roll_rad=roll, forced_roll_t_s=now_s)
    if used & 0b10000010 or used == 0b10000000:
        out = replace(out, forced_pitch_rad=pitch, forced_pitch_t_s=now_s)
    if (int(type_mask) ^ 0xFF) & 0b01000000:
        out = replace(out, forced_throttle_pct=100.0 * thrust, forced_throttle_t_s=now_s)
    return out


@dataclass(frozen=True, slots=True, kw_only=True)
class ArduPlaneGuided:
    """The guidance of ArduPlane's GUIDED: the loiter round the guided point and what the companion commanded."""

    loiter: Circle
    commands: GuidedCommands = GuidedCommands()
    #: Home altitude AMSL, m: L1 scales the loiter radius with the air density there (EAS2TAS^2).
    home_alt_m: float = 0.0


def eas2tas(alt_amsl_m: float) -> float:
    """True/equivalent airspeed ratio in the ISA troposphere: ``sqrt(rho0 / rho)``."""
    ratio = (1.0 - 2.25577e-5 * min(max(alt_amsl_m, -500.0), 11000.0)) ** 4.2559
    return 1.0 / math.sqrt(ratio)


def loiter_radius_m(radius_m: float, alt_amsl_m: float) -> float:
    """``AP_L1_Control::loiter_radius`` with no loiter bank limit set: ``radius * eas2tas_sq``.

    This is why ArduPlane SITL loiters wider than asked (ENVIRONMENT.md: about 16 m on 250 m at 100 m above
    CMAC, 584 m AMSL: 250 x 1.068 = 267 m).
    """
    return radius_m * eas2tas(alt_amsl_m) ** 2


# ------------------------------------------------------------------------------------------------- L1 loiter


def l1_loiter_lat_accel(
    pos_ne: Vec2,
    ground_vel_ne: Vec2,
    centre_ne: Vec2,
    radius_m: float,
    direction: int,
    period_s: float,
    damping: float,
    yaw_rad: float = 0.0,
) -> float:
    """``AP_L1_Control::update_loiter``'s lateral acceleration demand (m/s^2, > 0 right); direction +1 cw, -1 ccw."""
    omega = 2.0 * math.pi / period_s
    kx, kv, k_l1 = omega * omega, 2.0 * damping * omega, 4.0 * damping * damping
    gs = max(math.hypot(*ground_vel_ne), 1.0)
    l1_dist = 0.3183099 * damping * period_s * gs
    a_air = (pos_ne[0] - centre_ne[0], pos_ne[1] - centre_ne[1])
    dist = math.hypot(*a_air)
    if dist > 0.1:
        a_unit = (a_air[0] / dist, a_air[1] / dist)
    elif math.hypot(*ground_vel_ne) > 0.1:
        v = math.hypot(*ground_vel_ne)
        a_unit = (ground_vel_ne[0] / v, ground_vel_ne[1] / v)
    else:
        a_unit = (math.cos(yaw_rad), math.sin(yaw_rad))
    xtrack_vel_cap = cross2(a_unit, ground_vel_ne)
    ltrack_vel_cap = -(ground_vel_ne[0] * a_unit[0] + ground_vel_ne[1] * a_unit[1])
    nu = max(-math.pi / 2.0, min(math.pi / 2.0, math.atan2(xtrack_vel_cap, ltrack_vel_cap)))
    lat_cap = k_l1 * gs * gs / l1_dist * math.sin(nu)
    xtrack_vel_circ = -ltrack_vel_cap
    xtrack_err_circ = dist - radius_m
    pd = xtrack_err_circ * kx + xtrack_vel_circ * kv
    vel_tangent = xtrack_vel_cap * direction
    if ltrack_vel_cap < 0.0 and vel_tangent < 0.0:
        pd = max(pd, 0.0)
    ctr = vel_tangent * vel_tangent / max(0.5 * radius_m, radius_m + xtrack_err_circ)
    lat_circ = direction * (pd + ctr)
    if xtrack_err_circ > 0.0 and direction * lat_cap < direction * lat_circ:
        return lat_cap
    return lat_circ


# --------------------------------------------------------------------------------------------- the response


@dataclass(frozen=True, slots=True, kw_only=True)
class ArduPlaneCtrl:
    """Controller state: roll reached, the heading PID's filtered error and integrator, slewed TECS targets."""

    roll_rad: float
    nav_roll_rad: float = 0.0
    heading_err_rad: float | None = None
    heading_i_cd: float = 0.0
    heading_t_s: float = -1.0
    airspeed_sp_mps: float | None = None
    alt_sp_down_m: float | None = None


def _heading_roll(
    cmds: GuidedCommands, ctrl: ArduPlaneCtrl, inp: ResponseInput, roll_limit_rad: float
) -> tuple[float, ArduPlaneCtrl]:
    s, p, dt = inp.state, inp.params, inp.dt_s
    if cmds.heading_type == "cog":
        gv = s.velocity_ned_mps
        course = math.atan2(gv[1], gv[0])
    else:
        course = s.yaw_rad
    error = wrap_pi(cmds.heading_rad - course)
    # AC_PID::update_error: a new command resets the integrator (reset_I) and the filter starts on the error
    fresh = ctrl.heading_t_s != cmds.heading_t_s or ctrl.heading_err_rad is None
    filt = error if fresh or ctrl.heading_err_rad is None else ctrl.heading_err_rad
    f_hz = float(p.get("GUIDED_FLTE", 5.0))
    if not fresh and f_hz > 0.0:
        alpha = dt / (dt + 1.0 / (2.0 * math.pi * f_hz))
        filt = filt + alpha * (wrap_pi(error - filt))
    i_cd = 0.0 if fresh else ctrl.heading_i_cd
    bank_limit = min(math.atan(cmds.heading_accel_limit_mps2 / GRAVITY_MPS2), roll_limit_rad)
    bank_limit_cd = math.degrees(bank_limit) * 100.0
    p_out = float(p.get("GUIDED_P", 5000.0)) * filt
    k_i = float(p.get("GUIDED_I", 0.0))
    if k_i > 0.0 and abs(p_out + i_cd) < bank_limit_cd:  # the saturation flag stops the integrator
        imax = float(p.get("GUIDED_IMAX", 10.0))
        i_cd = min(max(i_cd + k_i * filt * dt, -imax), imax)
    desired_cd = p_out + i_cd
    nav_roll = math.radians(min(max(desired_cd, -bank_limit_cd), bank_limit_cd) / 100.0)
    return nav_roll, replace(ctrl, heading_err_rad=filt, heading_i_cd=i_cd, heading_t_s=cmds.heading_t_s)


def _slew(current: float, target: float, rate: float, dt: float) -> float:
    step = rate * dt
    return current + min(max(target - current, -step), step)


def respond(inp: ResponseInput, ctrl: ArduPlaneCtrl | None, /) -> ResponseOutput:
    """One control step of ArduPlane's navigation, TECS stand-in and roll loop (see the module header)."""
    s, p, cfg, dt = inp.state, inp.params, inp.cfg, inp.dt_s
    given: Any = inp.guidance  # a vehicle Guidance, or the ArduPlaneGuided the autopilot's hook builds
    g: ArduPlaneGuided | Launch
    if isinstance(given, Circle):
        g = ArduPlaneGuided(loiter=given)
    elif isinstance(given, ArduPlaneGuided | Launch):
        g = given
    else:
        return _ideal.respond(inp, None)  # nothing else reaches a plane in this simulator
    if ctrl is None:
        ctrl = ArduPlaneCtrl(roll_rad=roll_from_state(s))
    t = s.t_s
    roll_limit = airframe_bank_limit_rad(s, cfg, math.radians(float(p.get("ROLL_LIMIT_DEG", 45.0))))
    pos = (s.position_ned_m[0], s.position_ned_m[1])
    gv = s.velocity_ned_mps
    ground_vel = (gv[0], gv[1])
    cruise = float(p.get("AIRSPEED_CRUISE", cfg.cruise_speed_mps))
    cmds = g.commands if isinstance(g, ArduPlaneGuided) else GuidedCommands()
    forced_roll = cmds.forced_roll(t)
    if isinstance(g, Launch):
        cmds = GuidedCommands(heading_type="cog", heading_rad=g.heading_rad, heading_accel_limit_mps2=1000.0)
    if forced_roll is not None:
        nav_roll = min(max(forced_roll, -roll_limit), roll_limit)
    elif cmds.heading_type != "none":
        nav_roll, ctrl = _heading_roll(cmds, ctrl, inp, roll_limit)
    else:
        assert isinstance(g, ArduPlaneGuided)
        c = g.loiter
        radius = loiter_radius_m(c.radius_m, g.home_alt_m - s.position_ned_m[2])
        lat = l1_loiter_lat_accel(
            pos,
            ground_vel,
            c.centre_ne_m,
            radius,
            1 if c.direction == "cw" else -1,
            float(p.get("NAVL1_PERIOD", 17.0)),
            float(p.get("NAVL1_DAMPING", 0.75)),
            s.yaw_rad,
        )
        nav_roll = min(max(math.atan(lat / GRAVITY_MPS2), -roll_limit), roll_limit)
    roll = roll_after(ctrl.roll_rad, nav_roll, float(p.get("RLL2SRV_TCONST", 0.5)), dt)
    a_lat = GRAVITY_MPS2 * math.tan(roll)

    # longitudinal: TECS towards the (slewed) guided airspeed and altitude, or the forced pitch / throttle
    if isinstance(g, Launch):
        speed_target, down_target = g.speed_mps, g.down_m
    else:
        speed_target = cmds.airspeed_mps if cmds.airspeed_mps is not None else cruise
        down_target = cmds.alt_down_m if cmds.alt_down_m is not None else g.loiter.down_m
    speed_sp = ctrl.airspeed_sp_mps if ctrl.airspeed_sp_mps is not None else s.airspeed_mps
    speed_sp = _slew(speed_sp, speed_target, cmds.airspeed_accel_mps2 if cmds.airspeed_mps is not None else 1000.0, dt)
    down_sp = ctrl.alt_sp_down_m if ctrl.alt_sp_down_m is not None else s.position_ned_m[2]
    down_sp = _slew(down_sp, down_target, cmds.alt_rate_mps if cmds.alt_down_m is not None else 1000.0, dt)
    tc = float(p.get("TECS_TIME_CONST", 5.0))
    a_along, a_down = longitudinal_accel(
        s,
        cfg,
        LongitudinalTarget(airspeed_mps=speed_sp, down_m=down_sp),
        speed_tc_s=tc,
        alt_tc_s=tc,
        climb_max_mps=float(p.get("TECS_CLMB_MAX", 5.0)),
        sink_max_mps=float(p.get("TECS_SINK_MAX", 5.0)),
    )
    speed = max(s.airspeed_mps, 1.0)
    forced_pitch = cmds.forced_pitch(t)
    if forced_pitch is not None:
        pitch = min(
            max(forced_pitch, math.radians(float(p.get("PTCH_LIM_MIN_DEG", -25.0)))),
            math.radians(float(p.get("PTCH_LIM_MAX_DEG", 20.0))),
        )
        # flight path = pitch (angle of attack neglected); the flight-path loop as in the TECS stand-in
        a_down = (-speed * math.sin(pitch) - s.velocity_air_ned_mps[2]) / 0.5
    forced_throttle = cmds.forced_throttle(t)
    if forced_throttle is not None:
        trim = float(p.get("TRIM_THROTTLE", 45.0))
        thr = min(max(forced_throttle, 0.0), 100.0)
        lo, hi = cfg.limits.accel_body_x_mps2
        excess = (thr - trim) / max(100.0 - trim, 1.0) * hi if thr >= trim else (trim - thr) / max(trim, 1.0) * lo
        gamma = math.atan2(-s.velocity_air_ned_mps[2], speed)
        a_along = excess - GRAVITY_MPS2 * math.sin(gamma)
    accel = compose_accel(s, a_along, a_lat, a_down)
    new = replace(ctrl, roll_rad=roll, nav_roll_rad=nav_roll, airspeed_sp_mps=speed_sp, alt_sp_down_m=down_sp)
    return ResponseOutput(accel_ned_mps2=accel, ctrl=new)
