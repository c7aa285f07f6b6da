"""Every frame the core sends while taking control, packed by the codec, parsed back by pymavlink, and judged by
the real autopilots' receive code (not by our simulator, which was written from the same reading as the service).

The rules below are transcribed from the autopilots' source (stored copies; see docs/autopilots.md):

PX4 (``src/modules/mavlink/mavlink_receiver.cpp``, ``handle_message_set_position_target_local_ned``): accepted when
``target_system`` is PX4's or 0 and ``target_component`` PX4's or 0; ``coordinate_frame`` must be MAV_FRAME_LOCAL_NED
(or BODY_NED) else "coordinate frame unsupported" and dropped; each of position / velocity / acceleration is NAN
where any of its ``*_IGNORE`` bits is set; acceleration with ``POSITION_TARGET_TYPEMASK_FORCE_SET`` (bit 9) is
dropped ("force not supported"); yaw / yawspeed NAN when bits 10 / 11 are set. ``src/modules/commander/
Commander.cpp`` (VEHICLE_CMD_DO_SET_MODE): ``base_mode = param1``, ``custom_main_mode = param2``,
``custom_sub_mode = param3``, used only when ``base_mode & VEHICLE_MODE_FLAG_CUSTOM_MODE_ENABLED``
(``px4_custom_mode.h``: OFFBOARD = main 6; AUTO = 4 with LOITER = sub 3). ``evaluate_target_ok``: a COMMAND_LONG
must name PX4's system and its component (or 0).

ArduCopter (``ArduCopter/GCS_MAVLink_Copter.cpp``, ``handle_message_set_position_target_local_ned``): ignored
outside a guided mode; frame must be LOCAL_NED, LOCAL_OFFSET_NED, BODY_NED or BODY_OFFSET_NED, else
``mode_guided.init(true)`` (stop); ``force_set && !acc_ignore`` stops; ``!pos_ignore && !vel_ignore`` ->
``set_destination_posvelaccel``; any other combination than the four it knows stops. Positions and velocities
in m, NED, converted to NEU (``-packet.z``). ``GCS_Common.cpp`` ``handle_command_do_set_mode``: param1 base mode
(CUSTOM_MODE_ENABLED), param2 the mode number (``ArduCopter/mode.h``: GUIDED 4, LOITER 5).
"""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink
from test_service_core import Rig

from companion.service._codec import MavlinkCodec
from companion.service._events import SendCommand, SendSetpoint

X_IGNORE, Y_IGNORE, Z_IGNORE = 1, 2, 4
VX_IGNORE, VY_IGNORE, VZ_IGNORE = 8, 16, 32
AX_IGNORE, AY_IGNORE, AZ_IGNORE = 64, 128, 256
FORCE_SET, YAW_IGNORE, YAW_RATE_IGNORE = 512, 1024, 2048
POS = X_IGNORE | Y_IGNORE | Z_IGNORE
VEL = VX_IGNORE | VY_IGNORE | VZ_IGNORE
ACC = AX_IGNORE | AY_IGNORE | AZ_IGNORE


def _on_wire(outputs: list) -> list[mavlink.MAVLink_message]:  # type: ignore[type-arg]
    codec = MavlinkCodec(system_id=1, component_id=191)
    parser = mavlink.MAVLink(None)
    msgs: list[mavlink.MAVLink_message] = []
    for o in outputs:
        if isinstance(o, SendSetpoint | SendCommand):
            msgs += parser.parse_buffer(codec.encode(o)) or []
    return msgs


def px4_setpoint(msg: mavlink.MAVLink_message, *, sysid: int = 1, compid: int = 1) -> dict[str, object] | None:
    """PX4's trajectory_setpoint from one SET_POSITION_TARGET_LOCAL_NED, or None where PX4 drops it."""
    if msg.target_system not in (0, sysid) or msg.target_component not in (0, compid):
        return None
    if msg.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
        return None
    m = msg.type_mask
    nan3 = (math.nan,) * 3
    pos = (msg.x, msg.y, msg.z) if not m & POS else nan3
    vel = (msg.vx, msg.vy, msg.vz) if not m & VEL else nan3
    acc = (msg.afx, msg.afy, msg.afz) if not m & ACC else nan3
    if all(math.isfinite(a) for a in acc) and m & FORCE_SET:
        return None
    return {"position": pos, "velocity": vel, "acceleration": acc, "yaw_nan": bool(m & YAW_IGNORE)}


def arducopter_setpoint(msg: mavlink.MAVLink_message) -> str:
    """Which ModeGuided setter ArduCopter calls for one SET_POSITION_TARGET_LOCAL_NED ('stop' = init(true))."""
    if msg.coordinate_frame not in (1, 7, 8, 9):
        return "stop"
    m = msg.type_mask
    pos_ignore, vel_ignore, acc_ignore = bool(m & POS), bool(m & VEL), bool(m & ACC)
    if m & FORCE_SET and not acc_ignore:
        return "stop"
    if not pos_ignore and not vel_ignore:
        return "posvelaccel"
    if pos_ignore and not vel_ignore:
        return "velaccel"
    if pos_ignore and vel_ignore and not acc_ignore:
        return "accel"
    if not pos_ignore and vel_ignore and acc_ignore:
        return "destination"
    return "stop"


@pytest.mark.parametrize("kind", ["copter", "plane"])
def test_px4_reads_every_setpoint_with_position_velocity_and_acceleration(kind: str) -> None:
    rig = Rig(flavor="px4", kind=kind)
    rig.take_control()
    rig.run(2.0)
    sps = [m for m in _on_wire(rig.out) if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
    assert len(sps) > 10
    for msg in sps:
        sp = px4_setpoint(msg)
        assert sp is not None, (msg.coordinate_frame, msg.type_mask, msg.target_system, msg.target_component)
        assert all(math.isfinite(v) for v in sp["position"])  # type: ignore[attr-defined]
        assert all(math.isfinite(v) for v in sp["velocity"])  # type: ignore[attr-defined]
        assert sp["yaw_nan"]  # PX4 keeps its own yaw (multicopter) / ignores it (fixed-wing)
        # the vehicle flies at -100 m down: z in NED metres, not up, not cm
        assert msg.z == pytest.approx(-100.0, abs=15.0)


def test_px4_offboard_and_hold_commands_use_main_and_sub_mode() -> None:
    rig = Rig(flavor="px4", kind="copter")
    rig.take_control()
    rig.out.clear()
    rig.out += rig.core.stop(rig.t, "test")
    cmds = [m for m in _on_wire(rig.out) if m.get_type() == "COMMAND_LONG" and m.command == 176]
    assert cmds, "no hold command"
    hold = cmds[0]
    assert (hold.target_system, hold.target_component) == (1, 1)
    assert int(hold.param1) & 1  # VEHICLE_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert int(hold.param1) & 128  # armed, as MAVSDK sends it (PX4 ignores the bit)
    assert (hold.param2, hold.param3) == (4.0, 3.0)  # AUTO.LOITER


def test_px4_offboard_request_is_main_mode_6_sub_0() -> None:
    rig = Rig(flavor="px4", kind="plane")
    rig.take_control()
    cmd = next(m for m in _on_wire(rig.out) if m.get_type() == "COMMAND_LONG" and m.command == 176)
    assert int(cmd.param1) & 1
    assert (cmd.param2, cmd.param3) == (6.0, 0.0)


def test_arducopter_takes_every_setpoint_as_position_velocity_acceleration() -> None:
    rig = Rig(flavor="ardupilot", kind="copter")
    rig.take_control()
    rig.run(2.0)
    msgs = _on_wire(rig.out)
    sps = [m for m in msgs if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
    assert len(sps) > 10
    assert {arducopter_setpoint(m) for m in sps} == {"posvelaccel"}
    guided = next(m for m in msgs if m.get_type() == "COMMAND_LONG" and m.command == 176)
    assert int(guided.param1) & 1 and guided.param2 == 4.0  # GUIDED
    rig.out.clear()
    rig.out += rig.core.stop(rig.t, "test")
    hold = next(m for m in _on_wire(rig.out) if m.get_type() == "COMMAND_LONG" and m.command == 176)
    assert hold.param2 == 5.0  # LOITER


def test_stream_rate_requests_are_interval_in_microseconds() -> None:
    """MAV_CMD_SET_MESSAGE_INTERVAL (511): param1 message id, param2 interval in us (PX4 ``set_message_interval
    ((int)roundf(param1), param2, param3)``; ArduPilot ``handle_command_set_message_interval``)."""
    rig = Rig(flavor="px4", kind="copter")
    out = rig.core.on_heartbeat_timer(10.0)
    msgs = [m for m in _on_wire(out) if m.get_type() == "COMMAND_LONG" and m.command == 511]
    ids = {int(m.param1): m.param2 for m in msgs}
    assert 32 in ids and 0 < ids[32] <= 1e6  # LOCAL_POSITION_NED at >= 1 Hz
    assert ids.get(245) == 5e5  # EXTENDED_SYS_STATE at 2 Hz
