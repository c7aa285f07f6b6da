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
from companion.service._events import Heartbeat, HomePosition, ParamValue, SendTimesync, TimesyncIn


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


def test_px4_home_position_gives_the_local_origin() -> None:
    """PX4 ``HOME_POSITION.hpp``: ``msg.x/y/z = home.x/y/z``, home's place in the local frame whose origin
    LOCAL_POSITION_NED is measured from. A vehicle armed 300 m north and 40 m west of where the EKF started:
    a DO_ORBIT centred on home's latitude/longitude is at local (300, -40), not (0, 0)."""
    from companion.service._vehicle import local_from_global

    data = _frame(
        mavlink.MAVLink_home_position_message(
            470_000_000, 80_000_000, 500_000, 300.0, -40.0, -2.0, [1, 0, 0, 0], 0, 0, 0
        )
    )
    (ev,) = MavlinkCodec(system_id=1, component_id=191).decode(data)
    assert isinstance(ev, HomePosition)
    n, e = local_from_global((ev.lat_deg, ev.lon_deg, ev.alt_m), 47.0, 8.0)
    assert n == pytest.approx(300.0, abs=0.05) and e == pytest.approx(-40.0, abs=0.05)
    assert ev.alt_m == pytest.approx(498.0)  # the origin is 2 m below home (home z = -2, NED)


def test_home_position_at_the_origin_is_unchanged() -> None:
    """ArduPilot ``GCS_Common.cpp`` ``send_home_position`` sends x = y = z = 0 (and PX4 does when home is the
    origin): home's own latitude/longitude/altitude."""
    data = _frame(
        mavlink.MAVLink_home_position_message(470_000_000, 80_000_000, 500_000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0)
    )
    (ev,) = MavlinkCodec(system_id=1, component_id=191).decode(data)
    assert isinstance(ev, HomePosition)
    assert (ev.lat_deg, ev.lon_deg, ev.alt_m) == pytest.approx((47.0, 8.0, 500.0))


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), 3.0e38, -2.0e6])
def test_home_position_with_a_broken_offset_keeps_home(bad: float) -> None:
    data = _frame(
        mavlink.MAVLink_home_position_message(470_000_000, 80_000_000, 500_000, bad, 10.0, 0.0, [1, 0, 0, 0], 0, 0, 0)
    )
    (ev,) = MavlinkCodec(system_id=1, component_id=191).decode(data)
    assert isinstance(ev, HomePosition)
    assert (ev.lat_deg, ev.lon_deg, ev.alt_m) == pytest.approx((47.0, 8.0, 500.0))
