"""The simulator's MAVLink 2 codec: bytes in -> typed events, messages out -> bytes. No sockets, no clock.

Built on pymavlink's ``MAVLink(None)`` (``parse_buffer`` to decode, ``msg.pack()`` to encode); this module is
also the one place where MAVLink's units and integer scalings (degE7, mm, cm/s, cdeg, x/y * 1e4 of local
COMMAND_INT) are turned into SI units and local NED, and back. Frames: local NED with the origin at home, a
flat-earth (equirectangular) projection about home for latitude/longitude.

:meth:`MavlinkCodec.receive` never raises: junk, truncated frames, CRC failures, unknown message ids and
messages pymavlink cannot unpack are counted in :class:`CodecStats` and dropped.

Every frame :meth:`MavlinkCodec.pack` makes carries the next sequence number (pymavlink's ``msg.pack()`` does not
advance ``MAVLink.seq``; only ``MAVLink.send()`` does, so it is advanced here, as the MAVLink C library's
``mavlink_finalize_message_chan`` does with ``status->current_tx_seq++``).

Each link (a remote address) has its own parser, so one sender's partial frame never swallows another's, and
its own receive statistics, :class:`RxStats`, counted the way PX4 counts them: PX4-Autopilot
``src/modules/mavlink/mavlink_receiver.cpp``, ``MavlinkReceiver::update_rx_stats()`` (commit d96ba2d), keeps per
(system, component) ``last_sequence`` and adds ``seq - (last + 1)`` lost messages, or ``seq + 255 - (last + 1)``
when the sequence went backwards ("Account for overflow during packet loss"); the first frame of a component
only records its sequence. That is why a sender stuck at sequence 0 shows 254 "lost" per frame: PX4's
``mavlink status`` reported 977 received and 247,904 lost from the companion (issue 10 row 1; 977 * 254 =
248,158). ArduPilot (``libraries/GCS_MAVLink/GCS_Common.cpp``, ``GCS_MAVLINK::update_receive()``) counts per
channel with the MAVLink C parser's ``mavlink_status_t`` (``packet_rx_success_count``, and as
``packet_rx_drop_count`` the parse errors), which :class:`RxStats` keeps as ``received`` and ``parse_errors``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from companion._statustext import Reassembler
from sitl_bridge.vehicle import Setpoint

__all__ = [
    "EARTH_RADIUS_M",
    "BadSetpoint",
    "CodecStats",
    "Command",
    "GlobalSetpoint",
    "Home",
    "LocalSetpoint",
    "MavlinkCodec",
    "Message",
    "RxStats",
    "SimSigning",
    "decode_setpoint",
    "global_from_local",
    "local_from_global",
    "to_event",
]

EARTH_RADIUS_M = 6378137.0
Message = Any  # a pymavlink MAVLink_message


@dataclass(frozen=True, slots=True, kw_only=True)
class Home:
    """Home position, which is also the local NED origin. Degrees and metres AMSL only here, at the codec."""

    lat_deg: float = 47.397742
    lon_deg: float = 8.545594
    alt_m: float = 488.0


def global_from_local(home: Home, north_m: float, east_m: float, down_m: float) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_m AMSL) of a local NED point."""
    lat = home.lat_deg + math.degrees(north_m / EARTH_RADIUS_M)
    lon = home.lon_deg + math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(home.lat_deg))))
    return lat, lon, home.alt_m - down_m


def local_from_global(home: Home, lat_deg: float, lon_deg: float) -> tuple[float, float]:
    """(north_m, east_m) of a latitude/longitude."""
    north = math.radians(lat_deg - home.lat_deg) * EARTH_RADIUS_M
    east = math.radians(lon_deg - home.lon_deg) * EARTH_RADIUS_M * math.cos(math.radians(home.lat_deg))
    return north, east


@dataclass(slots=True)
class CodecStats:
    messages_in: int = 0
    bad_frames: int = 0
    messages_out: int = 0


@dataclass(slots=True)
class ComponentRx:
    """One remote (system, component) on one link: PX4's ``_component_states[i]``."""

    last_sequence: int
    received: int = 1
    lost: int = 0


@dataclass(slots=True)
class RxStats:
    """Receive statistics of one link, as PX4's ``MavlinkReceiver::update_rx_stats`` keeps them."""

    components: dict[tuple[int, int], ComponentRx] = field(default_factory=dict)
    received: int = 0
    lost: int = 0
    parse_errors: int = 0

    def update(self, system_id: int, component_id: int, seq: int) -> None:
        key = (system_id, component_id)
        comp = self.components.get(key)
        self.received += 1
        if comp is None:
            if len(self.components) < MAX_REMOTE_COMPONENTS:  # PX4: "Max remote components ... used up"
                self.components[key] = ComponentRx(last_sequence=seq)
            return
        expected = (comp.last_sequence + 1) & 0xFF
        lost = seq + 255 - expected if seq < expected else seq - expected
        comp.lost += lost
        comp.received += 1
        comp.last_sequence = seq
        self.lost += lost


#: Messages an autopilot configured for signing still takes unsigned. PX4-Autopilot
#: ``src/modules/mavlink/mavlink_sign_control.cpp:46-50`` (commit 01819ec), ``unsigned_messages[]``: RADIO_STATUS,
#: ADSB_VEHICLE, COLLISION; ArduPilot ``libraries/GCS_MAVLink/GCS_Signing.cpp:87-90`` (commit 006b972),
#: ``accept_list[]`` of ``accept_unsigned_callback()`` (``:92``): RADIO_STATUS, RADIO (ArduPilot also takes
#: everything on channel 0, USB, ``:94``, which the simulator does not have).
UNSIGNED_ALLOWED: dict[str, frozenset[int]] = {"px4": frozenset({109, 246, 247}), "ardupilot": frozenset({109, 166})}


class SimSigning:
    """MAVLink 2 signing as an autopilot given a key does it: everything sent is signed; with ``require`` an
    unsigned or badly signed frame is dropped unless its message is in :data:`UNSIGNED_ALLOWED` (PX4's
    ``MavlinkSignControl::accept_unsigned()`` with ``PROTO_SIGN_ALWAYS``; ArduPilot's callback on a
    non-USB channel). Without ``require`` everything is taken (PX4's ``PROTO_SIGN_OPTIONAL``). The signature
    and replay checks are the companion's (:mod:`companion.service._signing`, the MAVLink spec's rules)."""

    def __init__(self, key: bytes, *, flavor: str, require: bool) -> None:
        from companion.service._signing import Signing

        self._signing = Signing(key)
        self.allowed = UNSIGNED_ALLOWED[flavor]
        self.require = require
        self.rejected = 0

    def attach(self, mav: Any) -> None:
        self._signing.attach(mav)

    def accept(self, msg: Message) -> bool:
        if not self.require or getattr(msg, "_signed", False) or msg.get_msgId() in self.allowed:
            return True
        self.rejected += 1
        return False


#: PX4's MAX_REMOTE_COMPONENTS (mavlink_receiver.h).
MAX_REMOTE_COMPONENTS = 16
#: Links whose parser state and statistics are kept (the oldest is forgotten first).
MAX_LINKS = 16
#: Senders whose chunked STATUSTEXT is being reassembled: one per link and remote component, as PX4's
#: MAX_REMOTE_COMPONENTS bounds what it keeps per sender (``companion fuzz`` found this table growing by one
#: entry for every new system/component id that sent a STATUSTEXT).
MAX_TEXT_SENDERS = MAX_LINKS * MAX_REMOTE_COMPONENTS


class MavlinkCodec:
    """Frames <-> pymavlink messages, as system ``system_id`` component ``component_id``."""

    def __init__(self, *, system_id: int = 1, component_id: int = 1) -> None:
        self.system_id = system_id
        self.component_id = component_id
        self._packer = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._parsers: dict[object, Any] = {}
        self.links: dict[object, RxStats] = {}
        self.stats = CodecStats()
        self.signing: SimSigning | None = None  # set by the shell when a key is configured
        self._texts: dict[tuple[object, int, int], Any] = {}
        #: STATUSTEXT received, reassembled from chunks as PX4 logs them: (system, component, severity, text)
        self.statustexts_in: list[tuple[int, int, int, str]] = []

    @staticmethod
    def _new_parser() -> Any:
        parser = mavlink.MAVLink(None)
        parser.robust_parsing = True
        return parser

    def _link(self, link: object) -> tuple[Any, RxStats]:
        parser = self._parsers.get(link)
        if parser is None:
            while len(self._parsers) >= MAX_LINKS:
                oldest = next(iter(self._parsers))
                del self._parsers[oldest]
                self.links.pop(oldest, None)
            parser = self._parsers[link] = self._new_parser()
            if self.signing is not None:
                self.signing.attach(parser)
            self.links[link] = RxStats()
        return parser, self.links[link]

    def receive(self, data: bytes, link: object = None) -> list[Message]:
        """Decode whatever complete frames ``data`` (with what ``link`` sent before) holds. Never raises."""
        parser, rx = self._link(link)
        try:
            msgs = parser.parse_buffer(data) or []
        except Exception:  # pymavlink raises assorted errors on crafted frames: map them all to "bad frame"
            self.stats.bad_frames += 1
            rx.parse_errors += 1
            self._parsers[link] = self._new_parser()
            if self.signing is not None:
                self.signing.attach(self._parsers[link])
            return []
        good = []
        for msg in msgs:
            if msg.get_type() in ("BAD_DATA", "UNKNOWN") or msg.get_msgId() < 0:
                self.stats.bad_frames += 1
                rx.parse_errors += 1
                continue
            rx.update(int(msg.get_srcSystem()), int(msg.get_srcComponent()), int(msg.get_seq()))
            if self.signing is not None and not self.signing.accept(msg):
                continue
            if msg.get_type() == "STATUSTEXT":
                self._statustext(link, msg)
            good.append(msg)
        self.stats.messages_in += len(good)
        return good

    def _statustext(self, link: object, msg: Message) -> None:
        """Reassemble chunked STATUSTEXT per link and sender as PX4 does (see companion._statustext)."""
        src = (link, int(msg.get_srcSystem()), int(msg.get_srcComponent()))
        asm = self._texts.get(src)
        if asm is None:  # at most MAX_TEXT_SENDERS senders' partial texts (the oldest sender is forgotten)
            while len(self._texts) >= MAX_TEXT_SENDERS:
                del self._texts[next(iter(self._texts))]
            asm = self._texts[src] = Reassembler()
        for severity, text in asm.feed(
            int(msg.severity), str(msg.text), int(getattr(msg, "id", 0)), int(getattr(msg, "chunk_seq", 0))
        ):
            self.statustexts_in.append((src[1], src[2], severity, text))
        del self.statustexts_in[:-200]

    def pack(self, msg: Message) -> bytes:
        """The frame for ``msg`` with the next sequence number (signed when a key is set)."""
        self.stats.messages_out += 1
        frame = bytes(msg.pack(self._packer))
        self._packer.seq = (self._packer.seq + 1) % 256
        return frame

    @property
    def packer(self) -> Any:
        return self._packer


# ---------------------------------------------------------------------------------------------- inbound events


@dataclass(frozen=True, slots=True, kw_only=True)
class Command:
    """COMMAND_LONG or COMMAND_INT. For COMMAND_INT, ``x``/``y`` are raw ints and ``frame`` is set."""

    command: int
    params: tuple[float, ...]  # param1..param7 (COMMAND_INT: param1..4, then x, y as floats, z)
    source: tuple[int, int]
    target_system: int
    target_component: int
    is_int: bool = False
    frame: int | None = None
    x: int = 0
    y: int = 0


@dataclass(frozen=True, slots=True, kw_only=True)
class LocalSetpoint:
    setpoint: Setpoint
    target_system: int


@dataclass(frozen=True, slots=True, kw_only=True)
class GlobalSetpoint:
    """SET_POSITION_TARGET_GLOBAL_INT converted to local NED (``setpoint``); ``alt_only_down_m`` for ArduPlane."""

    setpoint: Setpoint
    target_system: int


@dataclass(frozen=True, slots=True, kw_only=True)
class BadSetpoint:
    reason: str
    target_system: int
    frame: int = mavlink.MAV_FRAME_LOCAL_NED


@dataclass(frozen=True, slots=True, kw_only=True)
class Other:
    msg: Message = field(repr=False)


_IGNORE_X, _IGNORE_Y, _IGNORE_Z = 1, 2, 4
_IGNORE_VX, _IGNORE_VY, _IGNORE_VZ = 8, 16, 32
_IGNORE_AX, _IGNORE_AY, _IGNORE_AZ = 64, 128, 256
_FORCE = 512
_IGNORE_YAW = 1024


def _pair(mask: int, bx: int, by: int, what: str) -> bool | str:
    """True if the pair is used, False if ignored, or a reason string if only one of them is ignored."""
    ix, iy = bool(mask & bx), bool(mask & by)
    if ix != iy:
        return f"type_mask ignores only one of north/east {what}"
    return not ix


def decode_setpoint(msg: Message, home: Home) -> LocalSetpoint | GlobalSetpoint | BadSetpoint:
    """SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT -> a local NED :class:`Setpoint` (type_mask honoured)."""
    is_global = msg.get_type() == "SET_POSITION_TARGET_GLOBAL_INT"
    target = int(msg.target_system)
    frame = int(msg.coordinate_frame)
    mask = int(msg.type_mask)
    ok_frames: tuple[int, ...]
    if is_global:
        ok_frames = (
            mavlink.MAV_FRAME_GLOBAL,
            mavlink.MAV_FRAME_GLOBAL_INT,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        )
    else:
        ok_frames = (mavlink.MAV_FRAME_LOCAL_NED,)
    if frame not in ok_frames:
        return BadSetpoint(reason=f"setpoint frame {frame} not supported", target_system=target, frame=frame)
    use = {}
    for key, bx, by, what in (
        ("pos", _IGNORE_X, _IGNORE_Y, "position"),
        ("vel", _IGNORE_VX, _IGNORE_VY, "velocity"),
        ("acc", _IGNORE_AX, _IGNORE_AY, "acceleration"),
    ):
        r = _pair(mask, bx, by, what)
        if isinstance(r, str):
            return BadSetpoint(reason=r, target_system=target, frame=frame)
        use[key] = r
    if mask & _FORCE:
        return BadSetpoint(reason="force setpoints not supported", target_system=target, frame=frame)
    use_z, use_vz, use_az = not mask & _IGNORE_Z, not mask & _IGNORE_VZ, not mask & _IGNORE_AZ
    use_yaw = not mask & _IGNORE_YAW
    if not any((*use.values(), use_z, use_vz, use_az)):
        return BadSetpoint(reason="type_mask ignores every field", target_system=target, frame=frame)

    if is_global:
        xs, ys, zs = ("lat_int", "lon_int", "alt")
    else:
        xs, ys, zs = ("x", "y", "z")
    checks = [
        (use["pos"], (xs, ys)),
        (use_z, (zs,)),
        (use["vel"], ("vx", "vy")),
        (use_vz, ("vz",)),
        (use["acc"], ("afx", "afy")),
        (use_az, ("afz",)),
        (use_yaw, ("yaw",)),
    ]
    for used, names in checks:
        for name in names:
            if used and not math.isfinite(float(getattr(msg, name))):
                return BadSetpoint(reason=f"non-finite {name} in setpoint ignored", target_system=target, frame=frame)
    if is_global:
        pos = local_from_global(home, msg.lat_int * 1e-7, msg.lon_int * 1e-7) if use["pos"] else None
        if use_z:
            relative = frame in (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
            down = -float(msg.alt) if relative else home.alt_m - float(msg.alt)
        else:
            down = None
    else:
        pos = (float(msg.x), float(msg.y)) if use["pos"] else None
        down = float(msg.z) if use_z else None
    sp = Setpoint(
        position_ne_m=pos,
        down_m=down,
        velocity_ne_mps=(float(msg.vx), float(msg.vy)) if use["vel"] else None,
        v_down_mps=float(msg.vz) if use_vz else None,
        accel_ne_mps2=(float(msg.afx), float(msg.afy)) if use["acc"] else None,
        a_down_mps2=float(msg.afz) if use_az else None,
        yaw_rad=float(msg.yaw) if use_yaw else None,
    )
    if is_global:
        return GlobalSetpoint(setpoint=sp, target_system=target)
    return LocalSetpoint(setpoint=sp, target_system=target)


def to_event(msg: Message, home: Home) -> Command | LocalSetpoint | GlobalSetpoint | BadSetpoint | Other:
    """The typed event for a decoded message (commands and setpoints; everything else as :class:`Other`)."""
    kind = msg.get_type()
    source = (int(msg.get_srcSystem()), int(msg.get_srcComponent()))
    if kind == "COMMAND_LONG":
        return Command(
            command=int(msg.command),
            params=(msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7),
            source=source,
            target_system=int(msg.target_system),
            target_component=int(msg.target_component),
        )
    if kind == "COMMAND_INT":
        return Command(
            command=int(msg.command),
            params=(msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z),
            source=source,
            target_system=int(msg.target_system),
            target_component=int(msg.target_component),
            is_int=True,
            frame=int(msg.frame),
            x=int(msg.x),
            y=int(msg.y),
        )
    if kind in ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT"):
        return decode_setpoint(msg, home)
    return Other(msg=msg)
