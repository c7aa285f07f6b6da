"""Vehicle state tracking (pure): what we know about the autopilot, updated from decoded events.

All times are the service's clock (``now_s``, which runs at the vehicle's rate). Local NED throughout.
``turn_rate_rps`` is the heading rate estimated from successive velocities (> 0 turns right, i.e. ``cw``);
with position and velocity it predicts a vehicle that flies itself (loiter, orbit, hover) as an arc.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from companion.modes import MAV_MODE_FLAG_SAFETY_ARMED, Flavor, VehicleKind, flavor_from_autopilot, mode_name
from companion.service._events import ExtendedSysState, Heartbeat, HomePosition, LocalPosition
from companion.service._schedule import ArcSegment

__all__ = [
    "MAV_LANDED_STATE_IN_AIR",
    "VehicleState",
    "local_from_global",
    "on_extended_state",
    "on_heartbeat",
    "on_home",
    "on_position",
    "predict_arc",
]

MAV_LANDED_STATE_UNDEFINED = 0
MAV_LANDED_STATE_ON_GROUND = 1
MAV_LANDED_STATE_IN_AIR = 2
MAV_LANDED_STATE_TAKEOFF = 3
MAV_LANDED_STATE_LANDING = 4
_FIXED_WING_TYPES = frozenset({1, 19, 20, 21, 22, 23, 24, 25})  # fixed wing and VTOL types fly like planes
_EARTH_RADIUS_M = 6_378_137.0
_TURN_RATE_MIN_DT_S = 0.2
#: A position report this much older than the last one means the autopilot rebooted (its clock restarted), ms.
REBOOT_JUMP_MS = 10_000


@dataclass(frozen=True, slots=True)
class VehicleState:
    system_id: int | None = None
    flavor: Flavor | None = None
    kind: VehicleKind | None = None
    autopilot: int = 0
    mav_type: int = 0
    custom_mode: int = 0
    mode: str = "UNKNOWN"
    armed: bool = False
    heartbeat_s: float | None = None
    landed_state: int = MAV_LANDED_STATE_UNDEFINED
    position_ned_m: tuple[float, float, float] | None = None
    velocity_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    position_s: float | None = None
    time_boot_ms: int = 0
    turn_rate_rps: float = 0.0
    _ref_velocity: tuple[float, float] | None = None
    _ref_s: float = 0.0
    home: tuple[float, float, float] | None = None  # lat_deg, lon_deg, alt_m (MSL)
    reports_dropped: int = 0  # position reports older than (or the same as) the last one taken

    @property
    def altitude_m(self) -> float:
        return -self.position_ned_m[2] if self.position_ned_m else 0.0

    def airborne(self, *, altitude_min_m: float) -> bool:
        """Flying, as far as the service is concerned (see ``companion.service._requests.flying_reason``).

        MAVLink common.xml, enum MAV_LANDED_STATE: 2 IN_AIR "MAV is in air", 3 TAKEOFF "MAV currently taking
        off", 4 LANDING "MAV currently landing". PX4 sends TAKEOFF/LANDING only when its land detector says *not
        landed* (src/modules/mavlink/streams/EXTENDED_SYS_STATE.hpp, send(), lines 98-115: ON_GROUND if
        landed, else IN_AIR, refined to TAKEOFF/LANDING from the current position setpoint's type). So both are
        in the air; near the ground at their ends the vehicle is below the altitude band every setpoint must be
        inside, so there the altitude decides, as when the autopilot does not say.
        """
        if self.landed_state == MAV_LANDED_STATE_IN_AIR:
            return True
        if self.landed_state in (MAV_LANDED_STATE_TAKEOFF, MAV_LANDED_STATE_LANDING):
            return self.altitude_m >= altitude_min_m
        if self.landed_state == MAV_LANDED_STATE_UNDEFINED:
            return self.altitude_m >= altitude_min_m
        return False

    def heartbeat_age_s(self, now_s: float) -> float:
        return math.inf if self.heartbeat_s is None else now_s - self.heartbeat_s

    def position_age_s(self, now_s: float) -> float:
        return math.inf if self.position_s is None else now_s - self.position_s


def on_heartbeat(
    state: VehicleState, hb: Heartbeat, now_s: float, *, flavor: str = "auto", vehicle: str = "auto"
) -> VehicleState:
    """Update from an autopilot HEARTBEAT (the caller filters: component 1 of the vehicle's system)."""
    fl: Flavor | None = flavor_from_autopilot(hb.autopilot) if flavor == "auto" else flavor  # type: ignore[assignment]
    kind: VehicleKind = ("plane" if hb.mav_type in _FIXED_WING_TYPES else "copter") if vehicle == "auto" else vehicle  # type: ignore[assignment]
    mode = mode_name(fl, kind, hb.custom_mode) if fl else f"UNKNOWN({hb.custom_mode})"
    return replace(
        state,
        system_id=hb.system_id,
        flavor=fl,
        kind=kind,
        autopilot=hb.autopilot,
        mav_type=hb.mav_type,
        custom_mode=hb.custom_mode,
        mode=mode,
        armed=bool(hb.base_mode & MAV_MODE_FLAG_SAFETY_ARMED),
        heartbeat_s=now_s,
    )


def on_position(state: VehicleState, msg: LocalPosition, now_s: float) -> VehicleState:
    """A LOCAL_POSITION_NED, in the autopilot's time order: a report not newer (``time_boot_ms``) than the last
    one taken is a duplicate or was reordered by the link, and is dropped (counted in ``reports_dropped``);
    a jump back of more than :data:`REBOOT_JUMP_MS` is the autopilot rebooting and is taken."""
    if (
        state.position_s is not None
        and msg.time_boot_ms <= state.time_boot_ms
        and state.time_boot_ms - msg.time_boot_ms < REBOOT_JUMP_MS
    ):
        return replace(state, reports_dropped=state.reports_dropped + 1)
    vn, ve, _ = msg.velocity_ned_mps
    values = msg.position_ned_m + msg.velocity_ned_mps
    if not all(math.isfinite(x) for x in values):
        return state  # a NaN position is no position: it goes stale and the failsafe acts
    rate = state.turn_rate_rps
    ref, ref_s = state._ref_velocity, state._ref_s
    if ref is None or now_s - ref_s > 5.0:
        ref, ref_s = (vn, ve), now_s
    elif now_s - ref_s >= _TURN_RATE_MIN_DT_S:
        speed = math.hypot(vn, ve)
        if speed > 1.0 and math.hypot(*ref) > 1.0:
            d_psi = math.atan2(ref[0] * ve - ref[1] * vn, ref[0] * vn + ref[1] * ve)
            measured = d_psi / (now_s - ref_s)
            rate = measured if state.position_s is None or abs(rate) < 1e-12 else 0.5 * rate + 0.5 * measured
        else:
            rate = 0.0
        ref, ref_s = (vn, ve), now_s
    return replace(
        state,
        position_ned_m=msg.position_ned_m,
        velocity_ned_mps=msg.velocity_ned_mps,
        position_s=now_s,
        time_boot_ms=msg.time_boot_ms,
        turn_rate_rps=rate,
        _ref_velocity=ref,
        _ref_s=ref_s,
    )


def on_extended_state(state: VehicleState, msg: ExtendedSysState) -> VehicleState:
    """Take the landed state; one outside MAV_LANDED_STATE (common.xml: 0-4) says nothing and is ignored
    (``companion fuzz`` found a landed state of 5-255 read as "on the ground": the companion let go mid-air)."""
    if not MAV_LANDED_STATE_UNDEFINED <= msg.landed_state <= MAV_LANDED_STATE_LANDING:
        return state
    return replace(state, landed_state=msg.landed_state)


def on_home(state: VehicleState, msg: HomePosition) -> VehicleState:
    return replace(state, home=(msg.lat_deg, msg.lon_deg, msg.alt_m))


def local_from_global(home: tuple[float, float, float], lat_deg: float, lon_deg: float) -> tuple[float, float]:
    """(north_m, east_m) of a latitude/longitude relative to home (flat earth: fine within tens of km)."""
    d_lat = math.radians(lat_deg - home[0])
    d_lon = math.radians(lon_deg - home[1])
    return d_lat * _EARTH_RADIUS_M, d_lon * _EARTH_RADIUS_M * math.cos(math.radians(home[0]))


def predict_arc(state: VehicleState) -> ArcSegment:
    """The vehicle's own motion from its last position sample, as a constant-speed constant-turn arc."""
    assert state.position_ned_m is not None and state.position_s is not None
    n, e, d = state.position_ned_m
    vn, ve, _ = state.velocity_ned_mps
    if state.kind == "copter" and math.hypot(vn, ve) < 1.0:
        vn = ve = 0.0
    return ArcSegment(state.position_s, (n, e), (vn, ve), state.turn_rate_rps, d)
