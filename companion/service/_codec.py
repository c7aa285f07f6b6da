"""The MAVLink codec boundary: bytes <-> :mod:`companion.service._events`, with pymavlink's ``MAVLink(None)``.

No socket, no clock. ``decode(data)`` feeds ``parse_buffer`` and turns messages into our events (integer
scalings undone: degE7 -> degrees, mm -> m, cm/s -> m/s); ``encode(command)`` packs one of our commands.
Every exception pymavlink (or ``struct``) can raise is mapped here, at the boundary:

- while decoding: :data:`FOREIGN_DECODE_ERRORS` -> :class:`companion.errors.RemoteProtocolError` (the peer's fault)
- while encoding: :data:`FOREIGN_ENCODE_ERRORS` -> :class:`companion.errors.LocalProtocolError` (ours)

Frames with a bad CRC or junk between frames come back as :class:`BadFrame` events (robust parsing), so a noisy
link never raises at all.
"""

from __future__ import annotations

import math
import struct

from pymavlink.dialects.v20 import common as mavlink

from companion._statustext import CHUNK_CHARS, chunks
from companion.errors import LocalProtocolError, RemoteProtocolError
from companion.modes import MAV_TYPE_ONBOARD_CONTROLLER
from companion.service._events import (
    BadFrame,
    CommandAckIn,
    CommandRequest,
    ExtendedSysState,
    FollowTarget,
    Heartbeat,
    HomePosition,
    Ignored,
    InEvent,
    LocalPosition,
    OutCommand,
    ParamValue,
    SendCommand,
    SendCommandAck,
    SendCommandInt,
    SendHeartbeat,
    SendParamRequestRead,
    SendSetpoint,
    SendStatusText,
    SendTimesync,
    TimesyncIn,
)
from companion.service._peers import Meta
from companion.service._signing import Signing

__all__ = ["FOREIGN_DECODE_ERRORS", "FOREIGN_ENCODE_ERRORS", "MavlinkCodec"]

_EARTH_RADIUS_M = 6_378_137.0
_MAX_HOME_OFFSET_M = 1.0e6  # HOME_POSITION x/y/z beyond this are not a local frame (taken as 0)

#: Everything pymavlink's parser and message constructors are known to raise.
FOREIGN_DECODE_ERRORS: tuple[type[BaseException], ...] = (
    mavlink.MAVError,
    struct.error,
    ValueError,
    TypeError,
    IndexError,
    KeyError,
    AttributeError,
    OverflowError,
)
FOREIGN_ENCODE_ERRORS: tuple[type[BaseException], ...] = FOREIGN_DECODE_ERRORS

MAV_FRAME_LOCAL_NED = mavlink.MAV_FRAME_LOCAL_NED
MAV_AUTOPILOT_INVALID = mavlink.MAV_AUTOPILOT_INVALID


class MavlinkCodec:
    """Stateful only in what pymavlink needs (parser buffer, sequence numbers, our ids)."""

    def __init__(self, *, system_id: int, component_id: int, signing: Signing | None = None) -> None:
        self._mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._mav.robust_parsing = True
        self.bad_frames = 0
        self.frames_in = 0
        self._side = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.signing = signing
        self._text_id = 0
        if signing is not None:
            signing.attach(self._mav)
            signing.attach(self._side)

    def new_parser(self) -> mavlink.MAVLink:
        """A parser of its own for one peer (signature checks shared with every other peer's)."""
        parser = mavlink.MAVLink(None)
        parser.robust_parsing = True
        if self.signing is not None:
            self.signing.attach(parser)
        return parser

    def decode_from(self, parser: mavlink.MAVLink, data: bytes) -> list[tuple[InEvent, Meta]]:
        """Like :meth:`decode`, with ``parser`` (one peer's), and each event with its header's :class:`Meta`."""
        try:
            msgs = parser.parse_buffer(data) or []
        except FOREIGN_DECODE_ERRORS as exc:
            parser.buf = bytearray()
            parser.buf_index = 0
            self.bad_frames += 1
            raise RemoteProtocolError(f"unparsable MAVLink from peer: {type(exc).__name__}: {exc}") from None
        out: list[tuple[InEvent, Meta]] = []
        for msg in msgs:
            try:
                ev = self._event(msg)
            except FOREIGN_DECODE_ERRORS as exc:
                self.bad_frames += 1
                ev = BadFrame(f"{type(exc).__name__}: {exc}")
            if isinstance(ev, BadFrame):
                out.append((ev, Meta(0, 0)))
                continue
            out.append(
                (ev, Meta(int(msg.get_srcSystem()), int(msg.get_srcComponent()), bool(getattr(msg, "_signed", False))))
            )
        return out

    @property
    def system_id(self) -> int:
        return int(self._mav.srcSystem)

    @system_id.setter
    def system_id(self, value: int) -> None:
        self._mav.srcSystem = value
        self._side.srcSystem = value

    # ------------------------------------------------------------------ decode
    def decode(self, data: bytes) -> list[InEvent]:
        """Parse a chunk of bytes (any split: whole frames, byte by byte, with junk) into events."""
        try:
            msgs = self._mav.parse_buffer(data) or []
        except FOREIGN_DECODE_ERRORS as exc:
            self._mav.buf = bytearray()
            self._mav.buf_index = 0
            self.bad_frames += 1
            raise RemoteProtocolError(f"unparsable MAVLink from peer: {type(exc).__name__}: {exc}") from None
        out: list[InEvent] = []
        for msg in msgs:
            try:
                out.append(self._event(msg))
            except FOREIGN_DECODE_ERRORS as exc:
                self.bad_frames += 1
                out.append(BadFrame(f"{type(exc).__name__}: {exc}"))
        return out

    def _event(self, msg: mavlink.MAVLink_message) -> InEvent:
        name = msg.get_type()
        if name == "BAD_DATA":
            self.bad_frames += 1
            return BadFrame(str(getattr(msg, "reason", "bad data")))
        self.frames_in += 1
        src = msg.get_srcSystem()
        if name == "HEARTBEAT":
            return Heartbeat(
                src, msg.get_srcComponent(), msg.type, msg.autopilot, msg.base_mode, msg.custom_mode, msg.system_status
            )
        if name == "LOCAL_POSITION_NED":
            return LocalPosition(
                src,
                int(msg.time_boot_ms),
                (float(msg.x), float(msg.y), float(msg.z)),
                (float(msg.vx), float(msg.vy), float(msg.vz)),
            )
        if name == "HOME_POSITION":
            return _local_origin(src, msg)
        if name == "EXTENDED_SYS_STATE":
            return ExtendedSysState(src, int(msg.landed_state))
        if name == "COMMAND_LONG":
            p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
            return CommandRequest(
                src,
                msg.get_srcComponent(),
                msg.target_system,
                msg.target_component,
                int(msg.command),
                tuple(float(x) for x in p),  # type: ignore[arg-type]
            )
        if name == "COMMAND_INT":
            p = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
            return CommandRequest(
                src,
                msg.get_srcComponent(),
                msg.target_system,
                msg.target_component,
                int(msg.command),
                tuple(float(x) for x in p),  # type: ignore[arg-type]
                frame=int(msg.frame),
                x=int(msg.x),
                y=int(msg.y),
            )
        if name == "COMMAND_ACK":
            return CommandAckIn(
                src,
                int(msg.command),
                int(msg.result),
                msg.get_srcComponent(),
                int(msg.target_system),
                int(msg.target_component),
            )
        if name == "FOLLOW_TARGET":
            vel = tuple(float(v) for v in msg.vel)
            if not msg.est_capabilities & 2:  # bit 1: velocity valid
                vel = (math.nan, math.nan, math.nan)
            return FollowTarget(src, int(msg.timestamp), msg.lat * 1e-7, msg.lon * 1e-7, float(msg.alt), vel)  # type: ignore[arg-type]
        if name == "TIMESYNC":
            return TimesyncIn(src, int(msg.tc1), int(msg.ts1))
        if name == "PARAM_VALUE":  # (flight branch: limits read from the autopilot)
            pid = msg.param_id
            pid = pid.decode("ascii", "replace") if isinstance(pid, bytes | bytearray) else str(pid)
            return ParamValue(src, pid.rstrip("\x00"), float(msg.param_value), int(msg.param_type))
        return Ignored(name)

    # ------------------------------------------------------------------ encode
    def encode(self, cmd: OutCommand, *, side: bool = False) -> bytes:
        """Pack one command; LocalProtocolError if it cannot be represented (out-of-range ids, wrong types).

        A STATUSTEXT longer than 49 characters becomes several frames (MAVLink 2 chunks, one ``id``, ``chunk_seq``
        from 0; see :mod:`companion._statustext`), returned together. ``side=True`` numbers the frame
        from a second sequence: for frames that go to a ground station only (an ACK), so that the autopilot,
        which gets everything else, sees no gap (PX4 counts a gap as lost frames)."""
        mav = self._side if side else self._mav
        if isinstance(cmd, SendStatusText):
            parts = chunks(cmd.text.encode("ascii", "replace").decode("ascii"))
            if len(parts) > 1:
                self._text_id = self._text_id % 0xFFFF + 1  # 1..65535: 0 means "a single chunk"
                return b"".join(self._chunk(mav, cmd.severity, part, i) for i, part in enumerate(parts))
        try:
            frame = bytes(self._message(cmd).pack(mav))
        except FOREIGN_ENCODE_ERRORS as exc:
            raise LocalProtocolError(f"cannot encode {type(cmd).__name__}: {type(exc).__name__}: {exc}") from None
        # pymavlink's msg.pack() does not advance the sequence (only MAVLink.send() does): every frame went out
        # with sequence 0 and PX4 counted 254 lost per frame received (issue 10 row 1)
        mav.seq = (mav.seq + 1) % 256
        return frame

    def _chunk(self, mav: mavlink.MAVLink, severity: int, text: str, chunk_seq: int) -> bytes:
        frame = bytes(mav.statustext_encode(severity, text.encode("ascii"), self._text_id, chunk_seq).pack(mav))
        mav.seq = (mav.seq + 1) % 256
        return frame

    def _message(self, cmd: OutCommand) -> mavlink.MAVLink_message:
        m = self._mav
        if isinstance(cmd, SendHeartbeat):
            return m.heartbeat_encode(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0, cmd.system_status)
        if isinstance(cmd, SendSetpoint):
            (x, y, z), (vx, vy, vz), (ax, ay, az) = cmd.position_ned_m, cmd.velocity_ned_mps, cmd.accel_ned_mps2
            return m.set_position_target_local_ned_encode(
                cmd.time_boot_ms,
                cmd.target_system,
                cmd.target_component,
                MAV_FRAME_LOCAL_NED,
                cmd.type_mask,
                x,
                y,
                z,
                vx,
                vy,
                vz,
                ax,
                ay,
                az,
                0.0,
                0.0,
            )
        if isinstance(cmd, SendCommand):
            return m.command_long_encode(cmd.target_system, cmd.target_component, cmd.command, 0, *cmd.params)
        if isinstance(cmd, SendCommandInt):
            return m.command_int_encode(
                cmd.target_system, cmd.target_component, cmd.frame, cmd.command, 0, 0, *cmd.params, cmd.x, cmd.y, cmd.z
            )
        if isinstance(cmd, SendCommandAck):
            return m.command_ack_encode(cmd.command, cmd.result, 0, 0, cmd.target_system, cmd.target_component)
        if isinstance(cmd, SendStatusText):  # one chunk here; encode() sends long texts in several
            return m.statustext_encode(cmd.severity, cmd.text.encode("ascii", "replace")[:CHUNK_CHARS])
        if isinstance(cmd, SendTimesync):
            return m.timesync_encode(cmd.tc1, cmd.ts1)
        if isinstance(cmd, SendParamRequestRead):
            return m.param_request_read_encode(
                cmd.target_system, cmd.target_component, cmd.param_id.encode("ascii")[:16], -1
            )
        raise TypeError(f"not an outgoing command: {cmd!r}")


def _local_origin(src: int, msg: mavlink.MAVLink_message) -> HomePosition:
    """HOME_POSITION as the latitude/longitude/altitude of the *local frame's origin*.

    HOME_POSITION's x/y/z are home's position in the local NED frame: PX4 fills them from
    ``home_position.x/y/z`` (``src/modules/mavlink/streams/HOME_POSITION.hpp``: ``msg.x = home.x``).
    LOCAL_POSITION_NED and SET_POSITION_TARGET_LOCAL_NED are relative to the local origin (the EKF origin, set
    at the first GPS fix), not to home (set at arming), and every conversion the service makes between
    latitude/longitude and local metres (a DO_ORBIT or FOLLOW_TARGET centre, ArduPlane's DO_REPOSITION) needs
    the origin. Home is shifted back by x/y (flat earth) and its altitude up by z (NED down); non-finite x/y/z
    or beyond 1000 km (a hostile or broken sender) are taken as 0. ArduPilot sends x/y/z = 0 whatever the offset
    (``libraries/GCS_MAVLink/GCS_Common.cpp`` ``send_home_position``; its origin is in GPS_GLOBAL_ORIGIN,
    which the service does not read yet), so there home is still taken as the origin.
    """
    lat, lon, alt = msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3
    x, y, z = (float(v) for v in (msg.x, msg.y, msg.z))
    if not all(math.isfinite(v) and abs(v) <= _MAX_HOME_OFFSET_M for v in (x, y, z)):
        x = y = z = 0.0
    lat_o = lat - math.degrees(x / _EARTH_RADIUS_M)
    cos_lat = math.cos(math.radians(lat))
    lon_o = lon - math.degrees(y / (_EARTH_RADIUS_M * cos_lat)) if cos_lat > 1e-9 else lon
    return HomePosition(src, lat_o, lon_o, alt + z)
