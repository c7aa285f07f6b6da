"""Events the codec hands the core, and commands the core hands the codec (frozen value objects, no I/O).

Units are SI and radians/degrees as named; MAVLink's integer scalings (degE7, mm, cdeg) stop at the codec.
Vectors are local NED ``(north, east, down)`` unless named otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

Vec3 = tuple[float, float, float]

# ---------------------------------------------------------------- in (from the link)


@dataclass(frozen=True, slots=True)
class Heartbeat:
    system_id: int
    component_id: int
    mav_type: int
    autopilot: int
    base_mode: int
    custom_mode: int
    system_status: int


@dataclass(frozen=True, slots=True)
class LocalPosition:
    system_id: int
    time_boot_ms: int
    position_ned_m: Vec3
    velocity_ned_mps: Vec3


@dataclass(frozen=True, slots=True)
class HomePosition:
    system_id: int
    lat_deg: float
    lon_deg: float
    alt_m: float


@dataclass(frozen=True, slots=True)
class ExtendedSysState:
    system_id: int
    landed_state: int  # MAV_LANDED_STATE: 0 undefined, 1 on ground, 2 in air, 3 takeoff, 4 landing


@dataclass(frozen=True, slots=True)
class CommandRequest:
    """COMMAND_LONG (``frame is None``) or COMMAND_INT (``x``/``y`` raw int32, ``frame`` set)."""

    source_system: int
    source_component: int
    target_system: int
    target_component: int
    command: int
    params: tuple[float, float, float, float, float, float, float]
    frame: int | None = None
    x: int = 0
    y: int = 0


@dataclass(frozen=True, slots=True)
class CommandAckIn:
    system_id: int
    command: int
    result: int
    source_component: int = 1
    target_system: int = 0
    target_component: int = 0


@dataclass(frozen=True, slots=True)
class FollowTarget:
    """FOLLOW_TARGET: ``lat_deg``/``lon_deg``, ``alt_m`` (MSL), ``velocity_ned_mps`` (NaN if not sent)."""

    source_system: int
    timestamp_ms: int
    lat_deg: float
    lon_deg: float
    alt_m: float
    velocity_ned_mps: Vec3


@dataclass(frozen=True, slots=True)
class TimesyncIn:
    system_id: int
    tc1: int
    ts1: int


@dataclass(frozen=True, slots=True)
class Ignored:
    """A well-formed message the core has no use for (kept for counting)."""

    name: str


@dataclass(frozen=True, slots=True)
class ParamValue:
    """PARAM_VALUE: ``value`` as the float the frame carries; ``param_type`` is MAV_PARAM_TYPE (PX4 packs
    integer parameters bytewise into that float, ArduPilot casts them: the core decodes per flavour)."""

    system_id: int
    param_id: str
    value: float
    param_type: int


@dataclass(frozen=True, slots=True)
class BadFrame:
    """Bytes that did not parse (bad CRC, junk); the codec counts them and the core ignores them."""

    reason: str


InEvent = (
    Heartbeat
    | LocalPosition
    | HomePosition
    | ExtendedSysState
    | CommandRequest
    | CommandAckIn
    | FollowTarget
    | TimesyncIn
    | ParamValue
    | Ignored
    | BadFrame
)

# ---------------------------------------------------------------- out (to the link)


@dataclass(frozen=True, slots=True)
class SendHeartbeat:
    system_status: int  # MAV_STATE: 3 standby, 4 active


@dataclass(frozen=True, slots=True)
class SendSetpoint:
    """SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED (checked by the core before it is made)."""

    time_boot_ms: int
    target_system: int
    target_component: int
    type_mask: int
    position_ned_m: Vec3
    velocity_ned_mps: Vec3
    accel_ned_mps2: Vec3


@dataclass(frozen=True, slots=True)
class SendCommand:
    """COMMAND_LONG to the autopilot."""

    target_system: int
    target_component: int
    command: int
    params: tuple[float, float, float, float, float, float, float]


@dataclass(frozen=True, slots=True)
class SendCommandInt:
    """COMMAND_INT to the autopilot: ``x``/``y`` already scaled by the caller's frame (degE7 for global frames),
    ``z`` in metres. ArduPlane reads DO_REPOSITION and the GUIDED_CHANGE_* commands only as COMMAND_INT."""

    target_system: int
    target_component: int
    command: int
    frame: int
    params: tuple[float, float, float, float]
    x: int = 0
    y: int = 0
    z: float = 0.0


@dataclass(frozen=True, slots=True)
class SendCommandAck:
    command: int
    result: int  # MAV_RESULT
    target_system: int
    target_component: int


@dataclass(frozen=True, slots=True)
class SendStatusText:
    severity: int  # MAV_SEVERITY: 3 error, 4 warning, 6 info
    text: str


@dataclass(frozen=True, slots=True)
class SendTimesync:
    tc1: int
    ts1: int


@dataclass(frozen=True, slots=True)
class SendParamRequestRead:
    """PARAM_REQUEST_READ of one parameter by name (param_index -1)."""

    target_system: int
    target_component: int
    param_id: str


OutCommand = (
    SendHeartbeat
    | SendSetpoint
    | SendCommand
    | SendCommandInt
    | SendCommandAck
    | SendStatusText
    | SendTimesync
    | SendParamRequestRead
)
