"""What the ArduPlane executor puts on the wire, decoded by pymavlink and judged by ArduPlane's own rules.

Expected values come from ArduPilot master (2025), ``ArduPlane/GCS_MAVLink_Plane.cpp``:

- ``handle_command_int_guided_slew_commands``, case MAV_CMD_GUIDED_CHANGE_HEADING: ``if (packet.param2 < 0.0f ||
  packet.param2 >= 360.0f) return MAV_RESULT_DENIED;`` -- the check runs on the float32 that arrived, not on
  the double we computed; ``HEADING_TYPE(packet.param1)``: 0 course over ground, 2 default (clears heading mode);
  ``target_heading_accel_limit = MAX(packet.param3, 0.05f)``.
- case MAV_CMD_GUIDED_CHANGE_SPEED: ``int(packet.param1) != SPEED_TYPE_AIRSPEED`` (0) is DENIED; param2 the
  airspeed, m/s; param3 the acceleration (``handle_change_airspeed(packet.param2, packet.param3)``).
- ``handle_command_int_do_reposition``: COMMAND_INT only; x/y degE7, z in metres in ``packet.frame``;
  ``param4`` non-zero = ``loiter_ccw``; ``param2 & MAV_DO_REPOSITION_FLAGS_CHANGE_MODE`` (1) enters GUIDED;
  ``param3 > 0`` is the loiter radius (``set_radius_and_direction``).
"""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.service._codec import MavlinkCodec
from companion.service._executors._arduplane import (
    clear_heading_command,
    heading_command,
    reposition_command,
    speed_command,
)


def _wire(cmd: object) -> mavlink.MAVLink_message:
    codec = MavlinkCodec(system_id=1, component_id=191)
    msgs = mavlink.MAVLink(None).parse_buffer(codec.encode(cmd))  # type: ignore[arg-type]
    assert msgs is not None and len(msgs) == 1
    return msgs[0]


def _arduplane_heading_result(msg: mavlink.MAVLink_message) -> str:
    """ArduPlane's verdict on a GUIDED_CHANGE_HEADING in GUIDED (GCS_MAVLink_Plane.cpp, quoted above)."""
    if msg.param2 < 0.0 or msg.param2 >= 360.0:
        return "DENIED"
    if int(msg.param1) not in (0, 1, 2):
        return "DENIED"
    return "ACCEPTED"


@pytest.mark.parametrize(
    "course_rad",
    [
        -1e-9,  # a hair west of north: 359.99999994 deg, float32 360.0
        2 * math.pi - 2e-7,  # 359.9999885 deg, float32 360.0
        2 * math.pi - 1e-12,
        0.0,
        -0.0,
        math.pi,
        2 * math.pi,
    ],
)
def test_heading_near_north_is_not_denied(course_rad: float) -> None:
    msg = _wire(heading_command(1, 1, course_rad, 3.0))
    assert msg.get_type() == "COMMAND_INT"
    assert msg.command == 43002
    assert _arduplane_heading_result(msg) == "ACCEPTED", msg.param2
    # the course stays what was asked: north within float32 resolution of 360 deg (1.5e-5 deg)
    err = (msg.param2 - math.degrees(course_rad) + 180.0) % 360.0 - 180.0
    assert abs(err) < 1e-4


def test_heading_fields() -> None:
    msg = _wire(heading_command(7, 1, math.radians(90.0), 3.0))
    assert (msg.target_system, msg.target_component) == (7, 1)
    assert msg.param1 == 0.0  # HEADING_TYPE_COURSE_OVER_GROUND
    assert msg.param2 == pytest.approx(90.0)
    assert msg.param3 == pytest.approx(3.0)  # accel limit, m/s^2 (ArduPlane takes MAX(param3, 0.05))


def test_clear_heading_is_type_default_and_passes_the_range_check() -> None:
    msg = _wire(clear_heading_command(1, 1))
    assert msg.command == 43002
    assert msg.param1 == 2.0  # HEADING_TYPE_DEFAULT -> GUIDED_HEADING_NONE
    assert _arduplane_heading_result(msg) == "ACCEPTED"


def test_change_speed_fields() -> None:
    msg = _wire(speed_command(1, 1, 18.5))
    assert msg.command == 43000
    assert int(msg.param1) == 0  # SPEED_TYPE_AIRSPEED, anything else DENIED
    assert msg.param2 == pytest.approx(18.5)
    assert msg.param3 == 0.0  # 0: ArduPlane slews at 1000 (as fast as it can)


@pytest.mark.parametrize(("direction", "ccw"), [("cw", 0.0), ("ccw", 1.0)])
def test_reposition_fields(direction: str, ccw: float) -> None:
    home = (47.0, 8.0, 500.0)
    msg = _wire(reposition_command(1, 1, home, (1000.0, 0.0), 120.0, 150.0, direction))
    assert msg.get_type() == "COMMAND_INT"  # ArduPlane handles DO_REPOSITION in COMMAND_INT only
    assert msg.command == 192
    assert msg.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT  # z above home, m
    assert int(msg.param2) & 1  # MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
    assert msg.param3 == pytest.approx(150.0)  # radius > 0 (a negative one is ignored by ArduPlane)
    assert msg.param4 == ccw  # non-zero = counter-clockwise
    assert msg.z == pytest.approx(120.0)
    # 1000 m north of 47 N: 1000 / 6378137 rad = 0.0089832 deg, in degE7
    assert msg.x == round((47.0 + math.degrees(1000.0 / 6378137.0)) * 1e7)
    assert msg.y == 80_000_000
