"""PX4 fixed-wing in OFFBOARD (and its loiter/orbit/take-off): how PX4 really flies what a companion streams.

Source read: PX4/PX4-Autopilot main (stored commits named below). Each behaviour is cited by file, function,
``:LINE`` at the commit named and a quoted line, so that it can still be found once the lines have moved.

**Offboard interpretation** (``src/modules/fw_mode_manager/FixedWingModeManager.cpp`` @000f5fd, ``Run()`` :2012,
the block after ``if (_control_mode.flag_control_offboard_enabled)`` :2110): each SET_POSITION_TARGET_LOCAL_NED
(a ``trajectory_setpoint``) *replaces* the position setpoint, with

- ``_pos_sp_triplet.current.cruising_speed = NAN; // ignored`` (:2118): the streamed speed is never flown; TECS
  holds the trim airspeed ``FW_AIRSPD_TRIM``;
- position N/E finite -> a position setpoint at that point; velocity N/E finite too -> ``vx, vy`` kept and,
  with a finite acceleration, ``loiter_radius = direction * |v|^2 / |a_normal|`` (:2154) where ``a_normal`` is the
  acceleration *minus its component along v* (``acceleration_normal = acceleration_sp_2d -
  acceleration_sp_2d.dot(normalized_velocity_sp_2d) * normalized_velocity_sp_2d``, :2151): the along-track
  acceleration is dropped, the speed is used only to turn the normal acceleration into a radius.

``set_control_mode_current()`` (:374): position *and* velocity -> ``FW_POSCTRL_MODE_AUTO_PATH`` ("Offboard position
with velocity setpoints", :392); position only -> ``FW_POSCTRL_MODE_AUTO`` (waypoint, "Offboard position setpoint
only", :396). ``control_auto_path()`` (:1060): ``navigatePathTangent(curr_pos_local, curr_wp_local,
velocity_2d.normalized(), ground_speed, _wind_vel, curvature)`` (:1073) with ``curvature = 1 / loiter_radius``
(0 when NaN): the path is the line through the setpoint along the velocity's direction, bent by that curvature;
where the setpoint lies *along* that line is ignored. ``control_auto_position()`` (:777) -> ``navigateWaypoint()``
(:848): the path is the line from the vehicle to the point (fly straight at it). A velocity without a position
(``handle_setpoint_type`` :726, velocity control :732) -> ``control_auto_velocity()`` (:859), ``navigateBearing``
on the velocity's bearing. The altitude comes from the setpoint's z (``current.alt = _reference_altitude -
trajectory_setpoint.position[2]``, :2164); a velocity z is a climb rate.

**Lateral guidance** (``src/lib/npfg/DirectionalGuidance.cpp`` @8312e85, ``guideToPath`` :47, ported whole, with
``adaptPeriod``, ``trackErrorBound``, ``lookAheadAngle``, ``bearingVec``, ``bearingFeasibility`` and
``lateralAccelFF``): a course setpoint and a lateral-acceleration feed-forward for the curvature. The course
becomes an air heading through the wind triangle (``CourseToAirspeedRefMapper.cpp`` @2cce95f:38), and
``AirspeedDirectionController::controlHeading`` (src/lib/npfg/AirspeedDirectionController.cpp @37b8ed8 :44) turns
the heading error into ``p_gain * (airspeed_vector x heading_sp_unit)`` (``return p_gain_ * cross_air_vel_err;``
:62), with ``p_gain = 4 pi damping / period`` (``setPGainFromPeriodAndDamping``, AirspeedDirectionController.hpp
@6b5e2f9 :70; its default ``p_gain_{0.8885f}`` :74 is NPFG_PERIOD 10 s, NPFG_DAMPING 0.7) and the full
``p_gain * airspeed`` beyond 90 deg of error (:56). ``FwLateralLongitudinalControl.cpp``:
``lateral_accel_sp = ... + _lat_control_sp.lateral_acceleration``, constrained to ``lateral_accel_max``, then
``roll_sp = mapLateralAccelerationToRollAngle(lateral_accel_sp)`` = ``atan(a / g)``.

**Parameters** (defaults from ``src/modules/fw_mode_manager/fw_mode_manager_params.yaml`` @02a11ab, group
"FW NPFG Control" :509 and "FW General" :340, each at its definition's line): NPFG_PERIOD 10 s (:511, ``default:
10.0`` :516; longer here for an airframe that cannot bank 50 deg, see :func:`vehicle_param_defaults`: the
simulator's choice, not PX4's), NPFG_DAMPING 0.7 (:522), NPFG_LB_PERIOD 1 (:532), NPFG_UB_PERIOD 1 (:540),
NPFG_ROLL_TC 0.5 s (:546), NPFG_PERIOD_SF 1.5 (:571), FW_R_LIM 50 deg (:364), FW_T_CLMB_R_SP 3 m/s (:440),
FW_T_SINK_R_SP 2 m/s (:452); FW_R_TC 0.4 s (``src/modules/fw_att_control/fw_att_control_params.yaml`` @5ba4d99
:5, ``default: 0.4`` :12; older trees: ``fw_att_control_params.c``); FW_AIRSPD_TRIM 15 m/s (the issue's SIH
runs; the nearer bound of the airframe's speed range when the simulator's limits exclude it, as TECS constrains
its setpoint to FW_AIRSPD_MIN..MAX).

Not modelled: TECS as an energy controller (a first-order airspeed and altitude response stands in, see
:mod:`sitl_bridge._fw_common`), NPFG's minimum ground speed / run-away prevention in strong wind, the altitude
first-order hold, waypoint acceptance, gliding when no altitude is given (the altitude is held instead), DO_CHANGE_SPEED.
Loiters and orbits fly trim: navigator gives a fixed-wing orbit its current cruising speed, not DO_ORBIT's
speed parameter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

from sitl_bridge._fw_common import (
    LongitudinalTarget,
    airframe_bank_limit_rad,
    compose_accel,
    course_to_heading,
    cross2,
    longitudinal_accel,
    roll_after,
    roll_from_state,
)
from sitl_bridge._response import ParamDef, ResponseInput, ResponseOutput
from sitl_bridge.vehicle import GRAVITY_MPS2, Circle, Launch, Setpoint, Track, VehicleConfig

__all__ = [
    "DEFAULT_TRIM_AIRSPEED_MPS",
    "PARAMS",
    "NpfgParams",
    "PathTarget",
    "Px4FwCtrl",
    "guide_to_path",
    "interpret_setpoint",
    "loiter_path",
    "respond",
    "vehicle_param_defaults",
]

Vec2 = tuple[float, float]
_SRC_MM = "src/modules/fw_mode_manager/fw_mode_manager_params.yaml"
#: FW_AIRSPD_TRIM as in the issue's SIH runs.
DEFAULT_TRIM_AIRSPEED_MPS = 15.0

PARAMS: tuple[ParamDef, ...] = (
    ParamDef(
        name="FW_AIRSPD_TRIM",
        default=DEFAULT_TRIM_AIRSPEED_MPS,
        unit="m/s",
        lo=0.5,
        hi=100.0,
        source="src/modules/fw_lateral_longitudinal_control/fw_lat_long_params.yaml FW_AIRSPD_TRIM",
    ),
    ParamDef(name="NPFG_PERIOD", default=10.0, unit="s", lo=1.0, hi=100.0, source=f"{_SRC_MM} NPFG_PERIOD"),
    ParamDef(name="NPFG_DAMPING", default=0.7, unit="", lo=0.1, hi=1.0, source=f"{_SRC_MM} NPFG_DAMPING"),
    ParamDef(name="NPFG_LB_PERIOD", default=1.0, unit="bool", lo=0.0, hi=1.0, source=f"{_SRC_MM} NPFG_LB_PERIOD"),
    ParamDef(name="NPFG_UB_PERIOD", default=1.0, unit="bool", lo=0.0, hi=1.0, source=f"{_SRC_MM} NPFG_UB_PERIOD"),
    ParamDef(name="NPFG_ROLL_TC", default=0.5, unit="s", lo=0.0, hi=2.0, source=f"{_SRC_MM} NPFG_ROLL_TC"),
    ParamDef(name="NPFG_PERIOD_SF", default=1.5, unit="", lo=1.0, hi=10.0, source=f"{_SRC_MM} NPFG_PERIOD_SF"),
    ParamDef(name="FW_R_LIM", default=50.0, unit="deg", lo=35.0, hi=75.0, source=f"{_SRC_MM} FW_R_LIM"),
    ParamDef(
        name="FW_R_TC",
        default=0.4,
        unit="s",
        lo=0.2,
        hi=1.0,
        source="src/modules/fw_att_control/fw_att_control_params.yaml FW_R_TC",
    ),
    ParamDef(name="FW_T_CLMB_R_SP", default=3.0, unit="m/s", lo=0.1, hi=20.0, source=f"{_SRC_MM} FW_T_CLMB_R_SP"),
    ParamDef(name="FW_T_SINK_R_SP", default=2.0, unit="m/s", lo=0.1, hi=20.0, source=f"{_SRC_MM} FW_T_SINK_R_SP"),
)

#: TECS stand-in time constants (FW_T_ALT_TC's default 5 s for the altitude; the same for the airspeed).
SPEED_TC_S = 5.0
ALT_TC_S = 5.0
# npfg constants (src/lib/npfg/DirectionalGuidance.hpp)
_EPS = 1.0e-6
_AIRSPEED_BUFFER_MPS = 1.5
_MIN_RADIUS_M = 0.5


def vehicle_param_defaults(cfg: VehicleConfig) -> dict[str, float]:
    """Defaults that depend on the airframe: FW_AIRSPD_TRIM within its speed range, NPFG_PERIOD for its agility.

    An airframe that cannot bank to FW_R_LIM (50 deg) at trim (the thesis plane, r_min 500 m: 4.7 deg at
    20 m/s) gets a longer NPFG period, as PX4's tuning guide asks of slow-turning aircraft ("increase the period
    if the vehicle oscillates"): scaled by sqrt(g tan(50 deg) / a_lat), so that the guidance's demand for a given
    track error keeps the same share of the acceleration the airframe has (this scaling is the simulator's: PX4
    itself defaults NPFG_PERIOD to 10 s, fw_mode_manager_params.yaml @02a11ab:516, and its SIH airplane,
    ROMFS/px4fmu_common/init.d-posix/airframes/10041_sihsim_airplane, does not change it). The ratio is taken at
    the default trim clamped into the speed range, not at a FW_AIRSPD_TRIM set later: 27.9 s for the lockstep
    tests' airframe (150 m, +-4 m/s^2) whatever it then flies.
    """
    lim = cfg.limits
    # TECS constrains its airspeed setpoint to FW_AIRSPD_MIN..MAX: a 15 m/s trim outside the airframe's range is
    # flown at the nearer bound, so that is what is served
    trim = min(max(DEFAULT_TRIM_AIRSPEED_MPS, lim.v_min_mps), lim.v_max_mps)
    a_lat = lim.accel_lat_max_mps2
    if lim.r_min_m > 0.0:
        a_lat = min(a_lat, trim * trim / lim.r_min_m)
    ratio = GRAVITY_MPS2 * math.tan(math.radians(50.0)) / max(a_lat, 1e-3)
    period = 10.0 * math.sqrt(ratio) if ratio > 1.0 else 10.0
    return {"FW_AIRSPD_TRIM": float(trim), "NPFG_PERIOD": round(min(period, 100.0), 1)}


@dataclass(frozen=True, slots=True, kw_only=True)
class NpfgParams:
    period_s: float = 10.0
    damping: float = 0.7
    roll_tc_s: float = 0.5
    period_sf: float = 1.5
    lb_period: bool = True
    ub_period: bool = True

    @classmethod
    def from_params(cls, p: Any) -> NpfgParams:
        return cls(
            period_s=float(p.get("NPFG_PERIOD", 10.0)),
            damping=float(p.get("NPFG_DAMPING", 0.7)),
            roll_tc_s=float(p.get("NPFG_ROLL_TC", 0.5)),
            period_sf=float(p.get("NPFG_PERIOD_SF", 1.5)),
            lb_period=p.get("NPFG_LB_PERIOD", 1.0) >= 0.5,
            ub_period=p.get("NPFG_UB_PERIOD", 1.0) >= 0.5,
        )


@dataclass(frozen=True, slots=True, kw_only=True)
class PathTarget:
    """What PX4 makes of a setpoint: follow a path, fly at a waypoint, or hold a bearing (local NED).

    ``path``: the line through ``point_ne_m`` along ``tangent_ne`` with signed ``curvature_per_m`` (> 0 turns
    clockwise); ``waypoint``: straight at ``point_ne_m``; ``bearing``: along ``tangent_ne``; ``none``: the setpoint
    has no horizontal part (wings level).
    """

    kind: Literal["path", "waypoint", "bearing", "none"]
    point_ne_m: Vec2 = (0.0, 0.0)
    tangent_ne: Vec2 = (1.0, 0.0)
    curvature_per_m: float = 0.0
    down_m: float | None = None
    v_down_mps: float | None = None


def interpret_setpoint(sp: Setpoint) -> PathTarget:
    """A SET_POSITION_TARGET_LOCAL_NED as FixedWingModeManager's offboard block converts it."""
    vel = sp.velocity_ne_mps
    pos = sp.position_ne_m
    down, v_down = sp.down_m, sp.v_down_mps
    if vel is not None and math.hypot(*vel) > _EPS:
        speed = math.hypot(*vel)
        t = (vel[0] / speed, vel[1] / speed)
        curvature = 0.0
        if sp.accel_ne_mps2 is not None:
            a = sp.accel_ne_mps2
            along = a[0] * t[0] + a[1] * t[1]
            an = (a[0] - along * t[0], a[1] - along * t[1])
            a_norm = math.hypot(*an)
            if a_norm > _EPS:  # PX4: a zero normal gives NaN radius -> curvature 0
                direction = cross2(t, (an[0] / a_norm, an[1] / a_norm))
                curvature = direction * a_norm / (speed * speed)
        if pos is not None:
            return PathTarget(
                kind="path", point_ne_m=pos, tangent_ne=t, curvature_per_m=curvature, down_m=down, v_down_mps=v_down
            )
        return PathTarget(kind="bearing", tangent_ne=t, down_m=down, v_down_mps=v_down)
    if pos is not None:
        return PathTarget(kind="waypoint", point_ne_m=pos, down_m=down, v_down_mps=v_down)
    return PathTarget(kind="none", down_m=down, v_down_mps=v_down)


def loiter_path(pos_ne: Vec2, circle: Circle) -> tuple[Vec2, Vec2, float]:
    """(closest point, unit tangent, signed curvature) of a loiter circle, as ``navigateLoiter`` sets them up."""
    rn, re = pos_ne[0] - circle.centre_ne_m[0], pos_ne[1] - circle.centre_ne_m[1]
    dist = math.hypot(rn, re)
    un, ue = (rn / dist, re / dist) if dist > 0.1 else (1.0, 0.0)
    point = (circle.centre_ne_m[0] + circle.radius_m * un, circle.centre_ne_m[1] + circle.radius_m * ue)
    if circle.direction == "cw":
        return point, (-ue, un), 1.0 / circle.radius_m
    return point, (ue, -un), -1.0 / circle.radius_m


# ------------------------------------------------------------------------------------------------------ NPFG


def _time_const(period: float, damping: float) -> float:
    return period * damping


def _track_error_bound(ground_speed: float, time_const: float) -> float:
    if ground_speed > 1.0:
        return ground_speed * time_const
    return 0.5 * time_const * (ground_speed * ground_speed + 1.0)


def _look_ahead_angle(normalized_track_error: float) -> float:
    return math.pi / 2.0 * (normalized_track_error - 1.0) ** 2


def _bearing_feasibility(
    wind_cross_bearing: float, wind_dot_bearing: float, airspeed: float, wind_speed: float
) -> float:
    wcb = wind_speed if wind_dot_bearing < 0.0 else abs(wind_cross_bearing)
    s = math.sin(math.pi * 0.5 * min(max((airspeed - wcb) / _AIRSPEED_BUFFER_MPS, 0.0), 1.0))
    return s * s


def _wind_factor(airspeed: float, wind_speed: float) -> float:
    if wind_speed > airspeed or airspeed < _EPS:
        return 2.0
    return 2.0 * (1.0 - math.sqrt(1.0 - min(1.0, wind_speed / airspeed)))


def _period_lower_bound(p: NpfgParams, air_turn_rate: float, wind_factor: float, feas_on_track: float) -> float:
    period_lb = math.pi * p.roll_tc_s / p.damping
    if air_turn_rate * wind_factor < _EPS or p.damping < 0.5:
        return period_lb
    windy_curved = 4.0 * math.pi * p.roll_tc_s * p.damping
    return windy_curved * feas_on_track + (1.0 - feas_on_track) * period_lb


def _period_upper_bound(p: NpfgParams, air_turn_rate: float, wind_factor: float, feas_on_track: float) -> float:
    if air_turn_rate * wind_factor > _EPS and feas_on_track > _EPS:
        return 4.0 * math.pi * p.damping / (air_turn_rate * wind_factor * feas_on_track)
    return math.inf


def _adapt_period(
    p: NpfgParams,
    ground_speed: float,
    airspeed: float,
    wind_speed: float,
    track_error: float,
    curvature: float,
    feas_on_track: float,
) -> float:
    period = p.period_s
    air_turn_rate = abs(curvature * airspeed)
    wind_factor = _wind_factor(airspeed, wind_speed)
    if p.lb_period and p.roll_tc_s > _EPS:
        lb_zero = _period_lower_bound(p, 0.0, wind_factor, feas_on_track) * p.period_sf
        lb = _period_lower_bound(p, air_turn_rate, wind_factor, feas_on_track) * p.period_sf
        bound = _track_error_bound(ground_speed, _time_const(lb_zero, p.damping))
        proximity = math.sin(_look_ahead_angle(min(max(track_error / bound, 0.0), 1.0))) ** 2
        lb = lb * proximity + (1.0 - proximity) * lb_zero
        period = max(lb, period)
        if p.ub_period:
            ub = _period_upper_bound(p, air_turn_rate, wind_factor, feas_on_track)
            if math.isfinite(ub) and period > ub:
                period = max(lb, ub) * proximity + (1.0 - proximity) * period
    return period


@dataclass(frozen=True, slots=True)
class GuidanceOut:
    course_rad: float
    lateral_accel_ff_mps2: float
    period_s: float
    signed_track_error_m: float


def guide_to_path(
    pos_ne: Vec2,
    ground_vel_ne: Vec2,
    wind_ne: Vec2,
    tangent: Vec2,
    point_on_path: Vec2,
    curvature: float,
    p: NpfgParams,
) -> GuidanceOut:
    """``DirectionalGuidance::guideToPath``: course setpoint and curvature feed-forward for a path (NED)."""
    ground_speed = math.hypot(*ground_vel_ne)
    air_vel = (ground_vel_ne[0] - wind_ne[0], ground_vel_ne[1] - wind_ne[1])
    airspeed = math.hypot(*air_vel)
    wind_speed = math.hypot(*wind_ne)
    rel = (pos_ne[0] - point_on_path[0], pos_ne[1] - point_on_path[1])
    ste = cross2(tangent, rel)
    wind_cross_upt = cross2(wind_ne, tangent)
    wind_dot_upt = wind_ne[0] * tangent[0] + wind_ne[1] * tangent[1]
    feas_on_track = _bearing_feasibility(wind_cross_upt, wind_dot_upt, airspeed, wind_speed)
    track_error = abs(ste)
    period = _adapt_period(p, ground_speed, airspeed, wind_speed, track_error, curvature, feas_on_track)
    bound = _track_error_bound(ground_speed, _time_const(period, p.damping))
    look_ahead = _look_ahead_angle(min(max(track_error / bound, 0.0), 1.0))
    proximity = math.sin(look_ahead) ** 2
    normal = (-tangent[1], tangent[0])
    sign = -1.0 if ste < 0.0 else 1.0
    unit_track_error = (-sign * normal[0], -sign * normal[1])
    bearing = (
        math.cos(look_ahead) * unit_track_error[0] + math.sin(look_ahead) * tangent[0],
        math.cos(look_ahead) * unit_track_error[1] + math.sin(look_ahead) * tangent[1],
    )
    feas = _bearing_feasibility(
        cross2(wind_ne, bearing), wind_ne[0] * bearing[0] + wind_ne[1] * bearing[1], airspeed, wind_speed
    )
    # lateralAccelFF, at the closest point of the path
    frame_curvature = curvature / max(1.0 - curvature * ste, abs(curvature) * _MIN_RADIUS_M)
    tangent_ground_speed = max(ground_vel_ne[0] * tangent[0] + ground_vel_ne[1] * tangent[1], 0.0)
    proj = math.sqrt(max(airspeed * airspeed - wind_cross_upt * wind_cross_upt, 0.0))
    speed_ratio = 1.0 + wind_dot_upt / max(proj, _EPS)
    ff = airspeed * speed_ratio * frame_curvature * tangent_ground_speed * feas * feas_on_track * proximity
    return GuidanceOut(
        course_rad=math.atan2(bearing[1], bearing[0]),
        lateral_accel_ff_mps2=ff,
        period_s=period,
        signed_track_error_m=ste,
    )


def _control_heading(p_gain: float, heading_sp: float, heading: float, airspeed: float) -> float:
    """``AirspeedDirectionController::controlHeading``: lateral acceleration (m/s^2, > 0 right)."""
    av = (math.cos(heading) * airspeed, math.sin(heading) * airspeed)
    unit_sp = (math.cos(heading_sp), math.sin(heading_sp))
    dot = av[0] * unit_sp[0] + av[1] * unit_sp[1]
    cross = cross2(av, unit_sp)
    if dot < 0.0:
        return p_gain * (-airspeed if cross < 0.0 else airspeed)
    return p_gain * cross


# --------------------------------------------------------------------------------------------- the response


@dataclass(frozen=True, slots=True, kw_only=True)
class Px4FwCtrl:
    """Controller state: the bank the attitude controller has reached, and the last guidance (for tests/logs)."""

    roll_rad: float
    course_sp_rad: float = 0.0
    track_error_m: float = 0.0


def _target_for(inp: ResponseInput) -> tuple[PathTarget, float]:
    """(lateral target, airspeed setpoint) for the guidance the mode gives."""
    g, s, p = inp.guidance, inp.state, inp.params
    trim = float(p.get("FW_AIRSPD_TRIM", DEFAULT_TRIM_AIRSPEED_MPS))
    if isinstance(g, Track):
        return interpret_setpoint(g.setpoint), trim
    if isinstance(g, Circle):
        point, tangent, curvature = loiter_path(s.position_ned_m[:2], g)
        # navigator's loiter/orbit leaves cruising_speed NAN for a fixed-wing: TECS flies trim here too
        return PathTarget(
            kind="path", point_ne_m=point, tangent_ne=tangent, curvature_per_m=curvature, down_m=g.down_m
        ), trim
    if isinstance(g, Launch):
        t = (math.cos(g.heading_rad), math.sin(g.heading_rad))
        return PathTarget(kind="bearing", tangent_ne=t, down_m=g.down_m), g.speed_mps
    return PathTarget(kind="none", down_m=s.position_ned_m[2]), trim


def respond(inp: ResponseInput, ctrl: Px4FwCtrl | None, /) -> ResponseOutput:
    """One control step of the PX4 fixed-wing position + attitude controllers (see the module header)."""
    s, p, cfg = inp.state, inp.params, inp.cfg
    roll = roll_from_state(s) if ctrl is None else ctrl.roll_rad
    target, airspeed_sp = _target_for(inp)
    npfg = NpfgParams.from_params(p)
    pos = (s.position_ned_m[0], s.position_ned_m[1])
    gv = s.velocity_ned_mps
    ground_vel = (gv[0], gv[1])
    wind = (s.wind_ned_mps[0], s.wind_ned_mps[1])
    airspeed = max(s.airspeed_mps, 0.1)
    if target.kind == "none":
        a_lat_sp, course, ste = 0.0, math.atan2(ground_vel[1], ground_vel[0]), 0.0
    else:
        if target.kind == "path":
            point, tangent, curvature = target.point_ne_m, target.tangent_ne, target.curvature_per_m
        elif target.kind == "waypoint":
            dn, de = target.point_ne_m[0] - pos[0], target.point_ne_m[1] - pos[1]
            dist = math.hypot(dn, de)
            if dist < 1e-3:  # on the point: hold the ground course (navigateWaypoint's degenerate case)
                speed = math.hypot(*ground_vel)
                tangent = (ground_vel[0] / speed, ground_vel[1] / speed) if speed > 0.1 else (1.0, 0.0)
                point = pos
            else:
                tangent, point = (dn / dist, de / dist), target.point_ne_m
            curvature = 0.0
        else:  # bearing: the path runs through the vehicle
            point, tangent, curvature = pos, target.tangent_ne, 0.0
        out = guide_to_path(pos, ground_vel, wind, tangent, point, curvature, npfg)
        course, ste = out.course_rad, out.signed_track_error_m
        heading_sp = course_to_heading(course, wind, airspeed)
        va = s.velocity_air_ned_mps
        heading = math.atan2(va[1], va[0]) if airspeed > 0.1 else s.yaw_rad
        p_gain = 4.0 * math.pi * npfg.damping / max(out.period_s, 1e-6)
        a_lat_sp = _control_heading(p_gain, heading_sp, heading, airspeed) + out.lateral_accel_ff_mps2
    r_lim = airframe_bank_limit_rad(s, cfg, math.radians(float(p.get("FW_R_LIM", 50.0))))
    a_max = GRAVITY_MPS2 * math.tan(r_lim)
    a_lat_sp = min(max(a_lat_sp, -a_max), a_max)
    roll_sp = math.atan(a_lat_sp / GRAVITY_MPS2)
    roll = roll_after(roll, roll_sp, float(p.get("FW_R_TC", 0.4)), inp.dt_s)
    a_lat = GRAVITY_MPS2 * math.tan(roll)
    a_along, a_down = longitudinal_accel(
        s,
        cfg,
        LongitudinalTarget(airspeed_mps=airspeed_sp, down_m=target.down_m, v_down_mps=target.v_down_mps)
        if target.down_m is not None or target.v_down_mps is not None
        else LongitudinalTarget(airspeed_mps=airspeed_sp, down_m=s.position_ned_m[2]),
        speed_tc_s=SPEED_TC_S,
        alt_tc_s=ALT_TC_S,
        climb_max_mps=float(p.get("FW_T_CLMB_R_SP", 3.0)),
        sink_max_mps=float(p.get("FW_T_SINK_R_SP", 2.0)),
    )
    accel = compose_accel(s, a_along, a_lat, a_down)
    return ResponseOutput(accel_ned_mps2=accel, ctrl=Px4FwCtrl(roll_rad=roll, course_sp_rad=course, track_error_m=ste))
