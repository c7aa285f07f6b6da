"""The MAVLink codec boundary: frames whole, byte by byte and with junk; every foreign exception mapped."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from companion.service import MavlinkCodec
from companion.service._events import (
    BadFrame,
    CommandRequest,
    FollowTarget,
    Heartbeat,
    LocalPosition,
    SendCommand,
    SendCommandAck,
    SendHeartbeat,
    SendSetpoint,
    SendStatusText,
    SendTimesync,
)

VEHICLE = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
GCS = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)


def frames() -> bytes:
    return b"".join(
        [
            VEHICLE.heartbeat_encode(1, 12, 129, 6 << 16, 4).pack(VEHICLE),
            VEHICLE.local_position_ned_encode(1234, 10.0, -20.0, -100.0, 1.0, 2.0, 0.0).pack(VEHICLE),
            GCS.command_int_encode(1, 191, 1, 34, 0, 0, 500.0, 20.0, 0.0, -1.0, 0, 15_000_000, -100.0).pack(GCS),
            GCS.follow_target_encode(
                5, 2, 515_000_000, -1_000_000, 120.0, [1.0, 2.0, 0.0], [0, 0, 0], [1, 0, 0, 0], [0, 0, 0], [0, 0, 0], 0
            ).pack(GCS),
        ]
    )


def kinds(events: list) -> list[str]:  # type: ignore[type-arg]
    return [type(e).__name__ for e in events]


def test_whole_frames_decode_with_units_undone() -> None:
    ev = MavlinkCodec(system_id=1, component_id=191).decode(frames())
    assert kinds(ev) == ["Heartbeat", "LocalPosition", "CommandRequest", "FollowTarget"]
    hb, pos, cmd, ft = ev
    assert isinstance(hb, Heartbeat) and hb.autopilot == 12 and hb.custom_mode == 6 << 16
    assert isinstance(pos, LocalPosition) and pos.position_ned_m == (10.0, -20.0, -100.0)
    assert isinstance(cmd, CommandRequest) and cmd.frame == 1 and cmd.y == 15_000_000 and cmd.params[0] == 500.0
    assert isinstance(ft, FollowTarget) and ft.lat_deg == pytest.approx(51.5) and ft.velocity_ned_mps[:2] == (1.0, 2.0)


def test_byte_by_byte_gives_the_same_events() -> None:
    codec = MavlinkCodec(system_id=1, component_id=191)
    out = []
    for b in frames():
        out += codec.decode(bytes([b]))
    assert kinds(out) == ["Heartbeat", "LocalPosition", "CommandRequest", "FollowTarget"]


@settings(max_examples=50, deadline=None)
@given(junk=st.lists(st.binary(min_size=1, max_size=40), min_size=4, max_size=4))
def test_junk_between_frames_never_raises_and_frames_survive(junk: list[bytes]) -> None:
    codec = MavlinkCodec(system_id=1, component_id=191)
    hb = VEHICLE.heartbeat_encode(1, 12, 129, 0, 4).pack(VEHICLE)
    data = b"".join(j.replace(b"\xfd", b"\x00").replace(b"\xfe", b"\x00") + hb for j in junk)
    ev = codec.decode(data)
    assert sum(isinstance(e, Heartbeat) for e in ev) == 4
    assert all(isinstance(e, Heartbeat | BadFrame) for e in ev)


def test_corrupted_frame_is_a_bad_frame_not_an_exception() -> None:
    codec = MavlinkCodec(system_id=1, component_id=191)
    raw = bytearray(VEHICLE.local_position_ned_encode(1, 1, 2, 3, 4, 5, 6).pack(VEHICLE))
    raw[12] ^= 0xFF
    ev = codec.decode(bytes(raw))
    assert not any(isinstance(e, LocalPosition) for e in ev)
    assert codec.bad_frames >= 1


def test_encoded_commands_parse_back() -> None:
    codec = MavlinkCodec(system_id=7, component_id=191)
    rx = mavlink.MAVLink(None)
    sp = SendSetpoint(1000, 7, 1, 0x0C00, (1.0, 2.0, -50.0), (20.0, 0.0, 0.0), (0.0, 0.8, 0.0))
    data = b"".join(
        codec.encode(c)
        for c in (
            SendHeartbeat(4),
            sp,
            SendCommand(7, 1, 176, (129.0, 6.0, 0, 0, 0, 0, 0)),
            SendCommandAck(34, 2, 255, 190),
            SendStatusText(4, "companion: " + "x" * 80),
            SendTimesync(0, 123),
        )
    )
    msgs = rx.parse_buffer(data)
    assert [m.get_type() for m in msgs] == [
        "HEARTBEAT",
        "SET_POSITION_TARGET_LOCAL_NED",
        "COMMAND_LONG",
        "COMMAND_ACK",
        "STATUSTEXT",
        "STATUSTEXT",
        "TIMESYNC",
    ]
    hb, spm, cmd, ack, text, text2, ts = msgs  # 91 characters: two MAVLink 2 chunks (issue 10 row 3)
    assert (text.id, text.chunk_seq, text2.id, text2.chunk_seq) == (1, 0, 1, 1)
    assert text.text + text2.text == "companion: " + "x" * 80
    assert hb.type == mavlink.MAV_TYPE_ONBOARD_CONTROLLER and hb.get_srcComponent() == 191 and hb.get_srcSystem() == 7
    assert spm.coordinate_frame == mavlink.MAV_FRAME_LOCAL_NED and spm.type_mask == 0x0C00
    assert (spm.x, spm.vx, spm.afy) == (1.0, 20.0, pytest.approx(0.8))
    assert cmd.command == 176 and cmd.param2 == 6.0
    assert ack.result == 2 and ack.target_system == 255
    assert len(text.text) <= 50
    assert ts.ts1 == 123
    assert math.isfinite(spm.z)
