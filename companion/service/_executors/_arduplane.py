"""The ArduPlane executor: GUIDED with course-over-ground commands from a path-following law on the companion.

What ArduPlane does (ArduPilot master; ``ArduPlane/GCS_MAVLink_Plane.cpp`` @000a54e and
``ArduPlane/mode_guided.cpp`` @04d54d3, lines below; the model of it is :mod:`sitl_bridge._fw_arduplane`):

- ``SET_POSITION_TARGET_LOCAL_NED`` / ``GLOBAL_INT`` change only the altitude in GUIDED, so a plane cannot be
  flown by the setpoints a multicopter gets.
- ``MAV_CMD_DO_REPOSITION`` (COMMAND_INT only, ``handle_command_int_do_reposition`` :550): with param2 bit
  ``MAV_DO_REPOSITION_FLAGS_CHANGE_MODE`` (1), or already in GUIDED, it enters GUIDED, sets the guided waypoint
  that GUIDED loiters round (``ModeGuided::navigate`` -> ``update_loiter(active_radius_m)``, mode_guided.cpp
  :104), takes param3 > 0 as the loiter radius and param4 non-zero as counter-clockwise
  (``set_radius_and_direction``, :598), and **clears the heading mode**
  (``guided_state.target_heading_type = GUIDED_HEADING_NONE``, :586).
- ``MAV_CMD_GUIDED_CHANGE_HEADING`` (43002, COMMAND_INT, ``handle_command_int_guided_slew_commands`` :626, the
  case :679): only in GUIDED (else FAILED); param2 must be in [0, 360) degrees (else DENIED, checked before
  param1, :687); param1 0 = course over ground, 1 = heading, 2 = back to the default (loiter round the guided
  waypoint); param3 is an acceleration limit, at least 0.05 m/s^2 (:714), turned into a bank limit
  ``atan(param3 / g)`` capped by ROLL_LIMIT_DEG (mode_guided.cpp :61). ``ModeGuided::update`` (mode_guided.cpp
  :30) then rolls ``nav_roll_cd = GUIDED_P * course error`` (:65, :70; AC_PID ``guidedHeading``, Parameters.h:
  P = 5000 cdeg per radian, I = D = 0) and TECS holds altitude and airspeed. The heading command has **no
  timeout**: it holds until DO_REPOSITION, heading type 2 or a mode change.
- ``MAV_CMD_GUIDED_CHANGE_SPEED`` (43000, :629): only in GUIDED, param1 must be 0 (airspeed), param2 the airspeed
  (refused outside AIRSPEED_MIN..MAX, formerly ARSPD_FBW_MIN..MAX: ``handle_change_airspeed``, mode_guided.cpp
  :126), param3 the acceleration (0 = as fast as it can).

So the executor, once the HEARTBEAT shows GUIDED, sends every ``heading_period_s`` (5 Hz) the course that a
path-following law asks for at the aircraft's projection on the plan (then the circle): the path's course,
minus ``atan(cross_track / lookahead)`` to steer back, plus the course *lead* that makes GUIDED_P produce the
bank the path's curvature needs (``atan(v^2 kappa / g) / GUIDED_P``), and CHANGE_SPEED once for the plan's speed.
Taking control is a DO_REPOSITION to the safe loiter point (the target circle's centre with its radius and
direction): any fallback of GUIDED (heading mode cleared, the companion gone quiet after a release) loiters there.
Every stop of the stream sends heading type 2 (:meth:`release`), so GUIDED falls back to that loiter; because
ArduPlane itself never times the heading out, a companion that dies cannot send it, which is what
:mod:`companion.service._executors._deadman` (a separate watchdog process) is for.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, replace
from typing import Any

from companion.modes import MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MAV_MODE_FLAG_SAFETY_ARMED
from companion.service._events import OutCommand, SendCommand, SendCommandInt
from companion.service._executors._base import ExecInput, ExecStep, plan_parts
from companion.service._executors._follow import FollowState, ahead_point, follow, predicted_start, reference_setpoint
from companion.service._executors._path import PathPoint
from companion.service._schedule import Setpoint
from companion.service._vehicle import VehicleState

__all__ = [
    "GUIDED_P_RAD_PER_RAD",
    "ArduPlaneHeadingExecutor",
    "clear_heading_command",
    "course_command_rad",
    "global_from_local",
    "heading_command",
    "reposition_command",
    "speed_command",
]

MAV_CMD_DO_SET_MODE = 176
MAV_CMD_DO_REPOSITION = 192
MAV_CMD_GUIDED_CHANGE_SPEED = 43000
MAV_CMD_GUIDED_CHANGE_HEADING = 43002
MAV_DO_REPOSITION_FLAGS_CHANGE_MODE = 1
MAV_FRAME_GLOBAL = 0
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
HEADING_TYPE_COURSE_OVER_GROUND = 0
HEADING_TYPE_DEFAULT = 2
SPEED_TYPE_AIRSPEED = 0
ARDUPLANE_GUIDED = 15
ARDUPLANE_LOITER = 12
#: GUIDED_P (AC_PID guidedHeading, ArduPlane/Parameters.h): 5000 centidegrees of roll per radian of course error
GUIDED_P_RAD_PER_RAD = math.radians(5000.0 / 100.0)
GRAVITY_MPS2 = 9.80665
_EARTH_RADIUS_M = 6_378_137.0


def course_command_rad(
    pt: PathPoint, *, speed_mps: float, lookahead_m: float, guided_p_rad_per_rad: float = GUIDED_P_RAD_PER_RAD
) -> float:
    """Course over ground to command, rad in [0, 2 pi), from north towards east.

    The path's course at the projection ``pt``, ``- atan(cross_track / lookahead)`` back towards the path (the
    cross-track error is > 0 right of it), plus the lead ``atan(v^2 kappa / g) / GUIDED_P`` at which ArduPlane's
    proportional course loop rolls to the bank that flies the path's curvature ``kappa`` at ``speed_mps``.
    """
    if not lookahead_m > 0 or not guided_p_rad_per_rad > 0:
        raise ValueError(f"lookahead_m and guided_p must be > 0, got {lookahead_m}, {guided_p_rad_per_rad}")
    correction = -math.atan(pt.cross_track_m / lookahead_m)
    bank_ff = math.atan(speed_mps * speed_mps * pt.kappa_inv_m / GRAVITY_MPS2)
    return (pt.course_rad + correction + bank_ff / guided_p_rad_per_rad) % (2.0 * math.pi)


def global_from_local(home: tuple[float, float, float], north_m: float, east_m: float) -> tuple[float, float]:
    """(lat_deg, lon_deg) of a local NED point relative to home (the inverse of ``local_from_global``)."""
    lat = home[0] + math.degrees(north_m / _EARTH_RADIUS_M)
    lon = home[1] + math.degrees(east_m / (_EARTH_RADIUS_M * math.cos(math.radians(home[0]))))
    return lat, lon


def heading_command(sysid: int, compid: int, course_rad: float, accel_limit_mps2: float) -> SendCommandInt:
    deg = math.degrees(course_rad) % 360.0
    # param2 travels as a float32: within 1.5e-5 deg below 360 it rounds to 360.0f, which ArduPlane DENIES
    # (GCS_MAVLink_Plane.cpp handle_command_int_guided_slew_commands: param2 < 0 || param2 >= 360)
    if struct.unpack("<f", struct.pack("<f", deg))[0] >= 360.0:
        deg = 0.0
    return SendCommandInt(
        sysid,
        compid,
        MAV_CMD_GUIDED_CHANGE_HEADING,
        MAV_FRAME_GLOBAL,
        (float(HEADING_TYPE_COURSE_OVER_GROUND), deg, float(accel_limit_mps2), 0.0),
    )


def clear_heading_command(sysid: int, compid: int) -> SendCommandInt:
    """Heading type 2: back to GUIDED's own loiter round the guided point (param2 0 passes the range check)."""
    return SendCommandInt(
        sysid, compid, MAV_CMD_GUIDED_CHANGE_HEADING, MAV_FRAME_GLOBAL, (float(HEADING_TYPE_DEFAULT), 0.0, 0.0, 0.0)
    )


def speed_command(sysid: int, compid: int, airspeed_mps: float) -> SendCommandInt:
    return SendCommandInt(
        sysid,
        compid,
        MAV_CMD_GUIDED_CHANGE_SPEED,
        MAV_FRAME_GLOBAL,
        (float(SPEED_TYPE_AIRSPEED), float(airspeed_mps), 0.0, 0.0),
    )


def reposition_command(
    sysid: int,
    compid: int,
    home: tuple[float, float, float],
    centre_ne_m: tuple[float, float],
    altitude_m: float,
    radius_m: float,
    direction: str,
) -> SendCommandInt:
    """DO_REPOSITION to loiter round ``centre_ne_m`` (local NED) at ``altitude_m`` above home, entering GUIDED."""
    lat, lon = global_from_local(home, *centre_ne_m)
    ccw = 1.0 if direction == "ccw" else 0.0
    return SendCommandInt(
        sysid,
        compid,
        MAV_CMD_DO_REPOSITION,
        MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        (-1.0, float(MAV_DO_REPOSITION_FLAGS_CHANGE_MODE), float(radius_m), ccw),
        round(lat * 1e7),
        round(lon * 1e7),
        float(altitude_m),
    )


def _set_mode(v: VehicleState, sysid: int, compid: int, mode: int) -> SendCommand:
    base = float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if v.armed else 0))
    return SendCommand(sysid, compid, MAV_CMD_DO_SET_MODE, (base, float(mode), 0.0, 0.0, 0.0, 0.0, 0.0))


def _point_of(sp: Setpoint, v: VehicleState) -> PathPoint | None:
    """A time-indexed setpoint (the predicted arc) as a path point, with the vehicle's cross-track error to it."""
    vn, ve, _ = sp.velocity_ned_mps
    speed = math.hypot(vn, ve)
    if speed < 1e-3 or v.position_ned_m is None:
        return None
    tn, te = vn / speed, ve / speed
    an, ae, _ = sp.accel_ned_mps2
    kappa = (vn * ae - ve * an) / speed**3
    dn, de = v.position_ned_m[0] - sp.position_ned_m[0], v.position_ned_m[1] - sp.position_ned_m[1]
    return PathPoint(0.0, (sp.position_ned_m[0], sp.position_ned_m[1]), (tn, te), kappa, speed, tn * de - te * dn)


@dataclass(frozen=True, slots=True)
class _HeadingState:
    follow: FollowState | None
    last_heading_s: float = -math.inf
    speed_sent_mps: float | None = None


@dataclass(frozen=True, slots=True)
class ArduPlaneHeadingExecutor:
    """GUIDED_CHANGE_HEADING at ``1 / heading_period_s`` from :func:`course_command_rad`, CHANGE_SPEED for the
    plan's speed, DO_REPOSITION to the safe loiter point to take control, heading type 2 to hand back."""

    accel_limit_mps2: float = 3.0
    lookahead_s: float = 5.0
    lookahead_min_m: float = 40.0
    heading_period_s: float = 0.2
    #: the curvature's bank is asked this far ahead (s of flight): the roll follows nav_roll with RLL2SRV_TCONST;
    #: a new plan is taken up that early too (its first turn's bank), see :func:`._follow.follow`
    curvature_lead_s: float = 0.5
    guided_p_rad_per_rad: float = GUIDED_P_RAD_PER_RAD
    name: str = "arduplane-heading"
    #: the heading mode has no timeout: the service runs :mod:`._deadman` while this executor streams
    needs_deadman: bool = True
    path_indexed: bool = True

    def lookahead_m(self, speed_mps: float) -> float:
        return max(self.lookahead_min_m, self.lookahead_s * speed_mps)

    def step(self, inp: ExecInput, state: Any) -> ExecStep:
        st = state if isinstance(state, _HeadingState) else _HeadingState(None)
        f = follow(inp, st.follow, lead_s=self.curvature_lead_s)
        if f.point is None:  # the plan is not in effect yet: hold the arc the vehicle was predicted to fly
            assert f.fallback is not None
            ref = f.fallback
            pt = _point_of(ref, inp.vehicle)
            if pt is None:
                return ExecStep((), ref, f.progress, replace(st, follow=None))
        else:
            pt = f.point
            ref = reference_setpoint(pt, f.down_m, inp.now_s)
        speed = pt.speed_mps
        vn, ve, _ = inp.vehicle.velocity_ned_mps
        ground = max(math.hypot(vn, ve), 1.0)
        cmds: list[OutCommand] = []
        st = replace(st, follow=f.state)
        if inp.active:
            sysid, comp = inp.link.system_id, inp.link.component_id
            if st.speed_sent_mps is None or abs(st.speed_sent_mps - speed) > 0.5:
                cmds.append(speed_command(sysid, comp, speed))
                st = replace(st, speed_sent_mps=speed)
            if inp.now_s - st.last_heading_s >= self.heading_period_s * 0.999:
                lead = (
                    ahead_point(f, pt, self.curvature_lead_s * ground)
                    if self.curvature_lead_s > 0 and f.point is not None
                    else pt
                )
                chi = course_command_rad(
                    replace(pt, kappa_inv_m=lead.kappa_inv_m),
                    speed_mps=ground,
                    lookahead_m=self.lookahead_m(ground),
                    guided_p_rad_per_rad=self.guided_p_rad_per_rad,
                )
                cmds.append(heading_command(sysid, comp, chi, self.accel_limit_mps2))
                st = replace(st, last_heading_s=inp.now_s)
        return ExecStep(tuple(cmds), ref, f.progress, st)

    def mode_command(self, inp: ExecInput, *, offboard: bool) -> SendCommand | SendCommandInt | None:
        """Take control: DO_REPOSITION to the safe loiter point (enters GUIDED); hand back: LOITER (12). The
        heading mode is cleared by :meth:`release`, which the core sends first whenever streaming stops."""
        v, sysid, comp = inp.vehicle, inp.link.system_id, inp.link.component_id
        if not offboard:
            return _set_mode(v, sysid, comp, ARDUPLANE_LOITER)
        _, hold = plan_parts(inp.schedule, math.inf)
        if hold is None or v.home is None:
            return _set_mode(v, sysid, comp, ARDUPLANE_GUIDED)
        return reposition_command(sysid, comp, v.home, hold.centre_ne_m, -hold.down_m, hold.radius_m, hold.direction)

    def replan_start(self, inp: ExecInput, state: Any, t_s: float) -> Setpoint | None:
        """A replan starts where the aircraft will be on the plan at ``t_s``, not where the clock is."""
        return predicted_start(inp, state.follow if isinstance(state, _HeadingState) else None, t_s)

    def release(self, inp: ExecInput) -> tuple[OutCommand, ...]:
        return (clear_heading_command(inp.link.system_id, inp.link.component_id),)
