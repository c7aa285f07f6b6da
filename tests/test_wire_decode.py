"""What the service reads from a real autopilot, encoded the way the autopilot encodes it (not the way our
simulator does), decoded by the codec.

- PX4 ``src/modules/mavlink/mavlink_parameters.cpp`` ``send_param``: an INT32 parameter goes out with
  ``param_type = MAVLINK_TYPE_INT32_T`` (6) and its four bytes ``memcpy``-ed into the float ``param_value``
  (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE); a FLOAT one with type 9. ArduPilot
  ``libraries/GCS_MAVLink/GCS_Param.cpp``: ``vp->cast_to_float(var_type)`` with the INT8/16/32 or REAL32 type.
- PX4 ``src/modules/commander/px4_custom_mode.h``: ``union px4_custom_mode { struct { uint16_t reserved;
  uint8_t main_mode; uint8_t sub_mode; }; uint32_t data; }`` -> HEARTBEAT.custom_mode = main << 16 | sub << 24
  (little-endian); ``MAV_MODE_FLAG_SAFETY_ARMED`` (128) in base_mode is the armed flag on both autopilots.
- TIMESYNC (PX4 ``mavlink_timesync.cpp``; ArduPilot ``GCS_Common.cpp`` ``handle_timesync``): a message with
  ``tc1 == 0`` is a request; the answer is ``tc1 = now in ns``, ``ts1 = the request's ts1``.
"""

from __future__ import annotations

import struct

import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.modes import mode_name
from companion.service._autopilot_limits import decode_param_value
from companion.service._codec import MavlinkCodec
from companion.service._events import Heartbeat, ParamValue, SendTimesync, TimesyncIn


def _frame(msg: mavlink.MAVLink_message, sysid: int = 1, compid: int = 1) -> bytes:
    return bytes(msg.pack(mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)))


def test_px4_int32_parameter_is_bytewise() -> None:
    as_float = struct.unpack("<f", struct.pack("<i", 1101))[0]  # PX4's memcpy of SYS_AUTOSTART = 1101
    data = _frame(mavlink.MAVLink_param_value_message(b"SYS_AUTOSTART", as_float, 6, 900, 3))
    (ev,) = MavlinkCodec(system_id=1, component_id=191).decode(data)
    assert isinstance(ev, ParamValue) and ev.param_id == "SYS_AUTOSTART" and ev.param_type == 6
    assert decode_param_value("px4", ev.value, ev.param_type) == 1101.0


@pytest.mark.parametrize(("flavor", "ptype"), [("px4", 9), ("ardupilot", 9), ("ardupilot", 4), ("ardupilot", 6)])
def test_real_float_parameters_pass_unchanged(flavor: str, ptype: int) -> None:
    data = _frame(mavlink.MAVLink_param_value_message(b"WPNAV_SPEED", 1000.0, ptype, 900, 3))
    (ev,) = MavlinkCodec(system_id=1, component_id=191).decode(data)
    assert isinstance(ev, ParamValue)
    assert decode_param_value(flavor, ev.value, ev.param_type) == 1000.0


def test_param_request_read_asks_by_name() -> None:
    """PX4 and ArduPilot look a parameter up by ``param_id`` only when ``param_index`` is -1 (16 chars, no NUL
    needed at 16)."""
    from companion.service._events import SendParamRequestRead

    codec = MavlinkCodec(system_id=1, component_id=191)
    (msg,) = mavlink.MAVLink(None).parse_buffer(codec.encode(SendParamRequestRead(1, 1, "FW_AIRSPD_TRIM"))) or []
    assert msg.get_type() == "PARAM_REQUEST_READ"
    assert (msg.target_system, msg.target_component, msg.param_index) == (1, 1, -1)
    assert msg.param_id == "FW_AIRSPD_TRIM"


@pytest.mark.parametrize(
    ("custom", "name"),
    [(6 << 16, "OFFBOARD"), ((4 << 16) | (3 << 24), "AUTO.LOITER"), ((4 << 16) | (5 << 24), "AUTO.RTL")],
)
def test_px4_heartbeat_custom_mode(custom: int, name: str) -> None:
    data = _frame(mavlink.MAVLink_heartbeat_message(1, 12, 1 | 128 | 8, custom, 4, 3))
    (ev,) = MavlinkCodec(system_id=1, component_id=191).decode(data)
    assert isinstance(ev, Heartbeat) and ev.custom_mode == custom and ev.base_mode & 128
    assert mode_name("px4", "plane", ev.custom_mode) == name


def test_timesync_request_is_answered_with_our_clock_and_their_stamp() -> None:
    from test_service_core import Rig

    rig = Rig(flavor="px4", kind="copter")
    out = rig.core.handle(TimesyncIn(1, 0, 123_456_789), 2.5)
    answers = [o for o in out if isinstance(o, SendTimesync)]
    assert answers == [SendTimesync(2_500_000_000, 123_456_789)]
    (msg,) = mavlink.MAVLink(None).parse_buffer(MavlinkCodec(system_id=1, component_id=191).encode(answers[0])) or []
    assert (msg.tc1, msg.ts1) == (2_500_000_000, 123_456_789)
