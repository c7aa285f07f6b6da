"""Request validation (pure): a MAVLink command addressed to the companion -> an :class:`OrbitRequest` or a refusal.

Accepted commands (to our component only; anything addressed elsewhere is not ours and is ignored):

- ``MAV_CMD_DO_ORBIT`` (34) as COMMAND_LONG (centre lat/lon in degrees in param5/6) or COMMAND_INT
  (``MAV_FRAME_LOCAL_NED``: x/y = north/east in metres * 1e4; global frames: degE7). param1 radius, > 0 clockwise,
  |radius| >= the turn radius; param2 tangential speed (NaN or 0: the default); companion extension: param4 = -1
  lets the planner arrive in either direction (the radius sign is then only a tie-break; negative "radians to
  orbit" are meaningless in the standard). NaN radius or centre is refused (no "current position" defaults for a
  transfer).
- ``MAV_CMD_DO_PAUSE_CONTINUE`` (193) with param1 = 0: stop (hand the vehicle back to the autopilot's hold).

A refusal is :class:`RequestRefused` carrying the MAV_RESULT to answer and a one-line reason for STATUSTEXT.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.dynamics import VehicleLimits
from companion.errors import CompanionError
from companion.service._events import CommandRequest
from companion.service._vehicle import VehicleState, local_from_global

__all__ = [
    "MAV_CMD_DO_ORBIT",
    "MAV_CMD_DO_PAUSE_CONTINUE",
    "OrbitRequest",
    "RequestRefused",
    "StopRequest",
    "parse_request",
]

MAV_CMD_DO_ORBIT = 34
MAV_CMD_DO_PAUSE_CONTINUE = 193
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_TEMPORARILY_REJECTED = 1
MAV_RESULT_DENIED = 2
MAV_RESULT_UNSUPPORTED = 3
MAV_RESULT_FAILED = 4
MAV_FRAME_LOCAL_NED = 1
_GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})
_DIRECTION_EITHER_PARAM4 = -1.0


class RequestRefused(CompanionError):
    def __init__(self, result: int, reason: str) -> None:
        self.result = result
        self.reason = reason
        super().__init__(reason)


@dataclass(frozen=True, slots=True, kw_only=True)
class OrbitRequest:
    """A circle to join (local NED centre), its direction, the speed to hold on it, and who asked."""

    centre_ne_m: tuple[float, float]
    radius_m: float
    direction: str  # "cw" | "ccw"
    either_direction: bool
    speed_mps: float
    source_system: int
    source_component: int


@dataclass(frozen=True, slots=True)
class StopRequest:
    source_system: int
    source_component: int


def default_speed_mps(limits: VehicleLimits, radius_m: float, configured_mps: float) -> float:
    if configured_mps > 0:
        return min(configured_mps, limits.max_turn_speed_mps(radius_m))
    if limits.v_min_mps > 0:
        return limits.v_min_mps
    return 0.5 * limits.max_turn_speed_mps(radius_m)


def parse_request(
    cmd: CommandRequest,
    *,
    vehicle: VehicleState,
    limits: VehicleLimits,
    allowed_gcs: tuple[int, ...],
    fence_radius_m: float,
    configured_speed_mps: float,
    altitude_min_m: float,
    now_s: float,
    position_timeout_s: float,
) -> OrbitRequest | StopRequest:
    """Validate ``cmd`` (already known to be addressed to us). Raises :class:`RequestRefused`."""
    if cmd.source_system not in allowed_gcs:
        raise RequestRefused(MAV_RESULT_DENIED, f"sender {cmd.source_system} not allowed")
    p = cmd.params
    if cmd.command == MAV_CMD_DO_PAUSE_CONTINUE:
        if p[0] != 0.0:
            raise RequestRefused(MAV_RESULT_UNSUPPORTED, "only pause (param1=0) is supported")
        return StopRequest(cmd.source_system, cmd.source_component)
    if cmd.command != MAV_CMD_DO_ORBIT:
        raise RequestRefused(MAV_RESULT_UNSUPPORTED, f"command {cmd.command} not supported")
    radius = p[0]
    if not math.isfinite(radius) or radius == 0.0:
        raise RequestRefused(MAV_RESULT_DENIED, f"orbit radius must be finite and non-zero, got {radius}")
    turn_r = limits.turn_radius_m
    if abs(radius) < turn_r - 1e-6:
        raise RequestRefused(MAV_RESULT_DENIED, f"radius {abs(radius):.0f} m below turn radius {turn_r:.0f} m")
    centre = _centre(cmd, vehicle)
    if math.hypot(*centre) + abs(radius) > fence_radius_m:
        raise RequestRefused(MAV_RESULT_DENIED, f"circle leaves the fence ({fence_radius_m:g} m)")
    speed = p[1]
    if math.isnan(speed) or speed == 0.0:
        speed = default_speed_mps(limits, abs(radius), configured_speed_mps)
    if not math.isfinite(speed) or speed < 0.0:
        raise RequestRefused(MAV_RESULT_DENIED, f"orbit speed must be finite and >= 0, got {speed}")
    v_hi = limits.max_turn_speed_mps(abs(radius))
    if not limits.v_min_mps <= speed <= v_hi + 1e-9:
        raise RequestRefused(MAV_RESULT_DENIED, f"speed {speed:.1f} m/s outside [{limits.v_min_mps:g}, {v_hi:.1f}] m/s")
    _check_vehicle(vehicle, altitude_min_m=altitude_min_m, now_s=now_s, position_timeout_s=position_timeout_s)
    return OrbitRequest(
        centre_ne_m=centre,
        radius_m=abs(radius),
        direction="cw" if radius > 0 else "ccw",
        either_direction=p[3] == _DIRECTION_EITHER_PARAM4,
        speed_mps=float(speed),
        source_system=cmd.source_system,
        source_component=cmd.source_component,
    )


def _centre(cmd: CommandRequest, vehicle: VehicleState) -> tuple[float, float]:
    if cmd.frame is None or cmd.frame in _GLOBAL_FRAMES:
        if cmd.frame is None:
            lat, lon = cmd.params[4], cmd.params[5]
        else:
            if cmd.x == 0x7FFFFFFF or cmd.y == 0x7FFFFFFF:
                raise RequestRefused(MAV_RESULT_DENIED, "orbit centre must be given (INT32_MAX refused)")
            lat, lon = cmd.x * 1e-7, cmd.y * 1e-7
        if not (math.isfinite(lat) and math.isfinite(lon)):
            raise RequestRefused(MAV_RESULT_DENIED, "orbit centre must be given (NaN refused)")
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise RequestRefused(MAV_RESULT_DENIED, f"orbit centre lat/lon out of range: {lat}, {lon}")
        if vehicle.home is None:
            raise RequestRefused(MAV_RESULT_TEMPORARILY_REJECTED, "home position unknown yet")
        return local_from_global(vehicle.home, lat, lon)
    if cmd.frame == MAV_FRAME_LOCAL_NED:
        if cmd.x == 0x7FFFFFFF or cmd.y == 0x7FFFFFFF:
            raise RequestRefused(MAV_RESULT_DENIED, "orbit centre must be given (INT32_MAX refused)")
        return cmd.x * 1e-4, cmd.y * 1e-4
    raise RequestRefused(MAV_RESULT_UNSUPPORTED, f"frame {cmd.frame} not supported (LOCAL_NED or global)")


def _check_vehicle(v: VehicleState, *, altitude_min_m: float, now_s: float, position_timeout_s: float) -> None:
    if v.flavor is None:
        raise RequestRefused(MAV_RESULT_TEMPORARILY_REJECTED, "no autopilot heartbeat yet")
    if not v.armed:
        raise RequestRefused(MAV_RESULT_DENIED, "vehicle disarmed")
    if not v.airborne(altitude_min_m=altitude_min_m):
        if v.landed_state in (3, 4):  # MAV_LANDED_STATE_TAKEOFF, _LANDING: in the air, but near the ground
            what = "taking off" if v.landed_state == 3 else "landing"
            raise RequestRefused(
                MAV_RESULT_TEMPORARILY_REJECTED, f"vehicle {what} at {v.altitude_m:.0f} m, below {altitude_min_m:g} m"
            )
        raise RequestRefused(MAV_RESULT_DENIED, "vehicle landed (not airborne)")
    if v.position_age_s(now_s) > position_timeout_s:
        raise RequestRefused(MAV_RESULT_TEMPORARILY_REJECTED, "no fresh position")
