"""The simulator's MAVLink core over an in-memory pair: framing, streams, commands, params, malformed input."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink
from sim_helpers import NAN, Pair

from companion.modes import MAV_AUTOPILOT_ARDUPILOTMEGA, MAV_AUTOPILOT_PX4, custom_mode, px4_custom_mode
from sitl_bridge.protocol import Home, global_from_local, local_from_global

ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
ACCEPTED, DENIED, UNSUPPORTED = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_UNSUPPORTED


@pytest.mark.parametrize("how", ["whole", "bytes", "junk"])
def test_commands_work_whether_frames_come_whole_byte_by_byte_or_between_junk(how):
    pair = Pair("px4", "copter")
    assert pair.result(ARM, 1, how=how) == ACCEPTED
    assert pair.ap.armed
    assert pair.result(ARM, 0, how=how) == ACCEPTED
    assert not pair.ap.armed
    assert pair.result(31999, how=how) == UNSUPPORTED  # an unknown command still gets its ACK
    if how == "junk":
        assert pair.ap.codec.stats.bad_frames > 0


def test_heartbeat_is_1hz_in_sim_time_and_carries_the_flavour():
    for flavor, vehicle, autopilot, mav_type, mode in [
        ("px4", "plane", MAV_AUTOPILOT_PX4, mavlink.MAV_TYPE_FIXED_WING, "AUTO.LOITER"),
        ("px4", "copter", MAV_AUTOPILOT_PX4, mavlink.MAV_TYPE_QUADROTOR, "AUTO.LOITER"),
        ("ardupilot", "copter", MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink.MAV_TYPE_QUADROTOR, "STABILIZE"),
        ("ardupilot", "plane", MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink.MAV_TYPE_FIXED_WING, "MANUAL"),
    ]:
        pair = Pair(flavor, vehicle)
        pair.run(10.0)
        hbs = [m for m in pair.received if m.get_type() == "HEARTBEAT"]
        assert len(hbs) == 11  # t = 0, 1, ..., 10
        hb = hbs[-1]
        assert (hb.autopilot, hb.type) == (autopilot, mav_type)
        assert hb.custom_mode == custom_mode(flavor, vehicle, mode)
        assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        assert all(m.get_srcSystem() == 1 and m.get_srcComponent() == 1 for m in pair.received)


def test_mode_change_and_arming_show_in_the_next_heartbeat():
    pair = Pair("ardupilot", "copter")
    pair.run(1.5)
    assert pair.result(mavlink.MAV_CMD_DO_SET_MODE, 1, 4) == ACCEPTED  # GUIDED
    assert pair.result(ARM, 1) == ACCEPTED
    start = len(pair.received)
    pair.run(1.0)
    hb = pair.since(start, "HEARTBEAT")[0]
    assert hb.custom_mode == 4
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED


def test_streams_and_what_they_say():
    pair = Pair("px4", "copter")
    start = len(pair.received)
    pair.run(2.0)
    counts = {
        k: len(pair.since(start, k))
        for k in (
            "LOCAL_POSITION_NED",
            "GLOBAL_POSITION_INT",
            "ATTITUDE",
            "SYS_STATUS",
            "EXTENDED_SYS_STATE",
            "HOME_POSITION",
        )
    }
    assert counts["LOCAL_POSITION_NED"] >= 20 and counts["GLOBAL_POSITION_INT"] >= 20 and counts["ATTITUDE"] >= 20
    assert counts["SYS_STATUS"] >= 2 and counts["EXTENDED_SYS_STATE"] >= 2 and counts["HOME_POSITION"] >= 1
    sys_status = pair.since(start, "SYS_STATUS")[-1]
    assert sys_status.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK
    assert sys_status.onboard_control_sensors_present & mavlink.MAV_SYS_STATUS_SENSOR_GPS
    assert pair.since(start, "EXTENDED_SYS_STATE")[-1].landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
    gpi = pair.since(start, "GLOBAL_POSITION_INT")[-1]
    assert gpi.time_boot_ms == pytest.approx(2000, abs=100)  # sim time
    assert (gpi.lat, gpi.lon, gpi.alt) == (round(Home().lat_deg * 1e7), round(Home().lon_deg * 1e7), 488000)


def test_set_message_interval_changes_disables_and_resets_a_stream():
    pair = Pair("px4", "copter")
    lpn = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
    assert pair.result(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, lpn, 20_000) == ACCEPTED  # 50 Hz
    start = len(pair.received)
    pair.run(2.0, every_s=0.01)
    assert len(pair.since(start, "LOCAL_POSITION_NED")) == pytest.approx(100, abs=3)
    assert pair.result(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, lpn, -1) == ACCEPTED
    start = len(pair.received)
    pair.run(2.0)
    assert pair.since(start, "LOCAL_POSITION_NED") == []
    assert pair.result(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, lpn, 0) == ACCEPTED
    start = len(pair.received)
    pair.run(2.0)
    assert len(pair.since(start, "LOCAL_POSITION_NED")) == pytest.approx(20, abs=2)
    assert pair.result(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1000) == DENIED


def test_request_message_autopilot_version_and_home():
    pair = Pair("px4", "plane")
    start = len(pair.received)
    assert pair.result(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == ACCEPTED
    av = pair.since(start, "AUTOPILOT_VERSION")
    assert len(av) == 1 and av[0].capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert pair.result(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION) == ACCEPTED
    assert len(pair.since(start, "HOME_POSITION")) == 1
    assert pair.result(mavlink.MAV_CMD_REQUEST_MESSAGE, 12345) == DENIED


def test_timesync_reply_uses_sim_time():
    pair = Pair("px4", "copter")
    pair.run(3.0)
    new = pair.send(mavlink.MAVLink_timesync_message(0, 123456789))
    reply = [m for m in new if m.get_type() == "TIMESYNC"]
    assert len(reply) == 1 and reply[0].ts1 == 123456789
    assert reply[0].tc1 == pytest.approx(3.0e9, rel=0.01)
    assert [m for m in pair.send(mavlink.MAVLink_timesync_message(5, 1)) if m.get_type() == "TIMESYNC"] == []


def test_parameter_protocol_list_read_set():
    pair = Pair("px4", "plane")
    new = pair.send(mavlink.MAVLink_param_request_list_message(1, 1))
    values = {m.param_id: m for m in new if m.get_type() == "PARAM_VALUE"}
    assert {"COM_OF_LOSS_T", "MIS_TAKEOFF_ALT", "SIM_V_MIN", "SIM_V_MAX", "SIM_R_MIN"} <= set(values)
    assert values["SIM_R_MIN"].param_value == 500.0
    assert all(m.param_count == len(values) for m in values.values())
    assert sorted(m.param_index for m in values.values()) == list(range(len(values)))

    new = pair.send(mavlink.MAVLink_param_request_read_message(1, 1, b"COM_OF_LOSS_T", -1))
    assert [m.param_value for m in new if m.get_type() == "PARAM_VALUE"] == [1.0]
    new = pair.send(mavlink.MAVLink_param_set_message(1, 1, b"COM_OF_LOSS_T", 2.5, mavlink.MAV_PARAM_TYPE_REAL32))
    assert [m.param_value for m in new if m.get_type() == "PARAM_VALUE"] == [2.5]
    assert pair.ap.params["COM_OF_LOSS_T"] == 2.5
    # a limit that would make the limits invalid: rejected, old value echoed, STATUSTEXT says why
    start = len(pair.received)
    new = pair.send(mavlink.MAVLink_param_set_message(1, 1, b"SIM_V_MIN", 40.0, mavlink.MAV_PARAM_TYPE_REAL32))
    assert [m.param_value for m in new if m.get_type() == "PARAM_VALUE"] == [20.0]
    assert any("v_max_mps" in t for t in pair.texts(start))
    new = pair.send(mavlink.MAVLink_param_set_message(1, 1, b"SIM_V_MAX", 35.0, mavlink.MAV_PARAM_TYPE_REAL32))
    assert [m.param_value for m in new if m.get_type() == "PARAM_VALUE"] == [35.0]
    assert pair.ap.limits.v_max_mps == 35.0
    new = pair.send(mavlink.MAVLink_param_set_message(1, 1, b"COM_OF_LOSS_T", NAN, mavlink.MAV_PARAM_TYPE_REAL32))
    assert [m.param_value for m in new if m.get_type() == "PARAM_VALUE"] == [2.5]
    ardu = Pair("ardupilot", "copter")
    new = ardu.send(mavlink.MAVLink_param_request_read_message(1, 1, b"", 0))
    assert [m.param_id for m in new if m.get_type() == "PARAM_VALUE"] == ["GUID_TIMEOUT"]


def test_commands_for_another_system_or_component_are_ignored():
    pair = Pair("px4", "copter")
    assert pair.command(ARM, 1, target=7) is None
    assert not pair.ap.armed
    new = pair.send(mavlink.MAVLink_command_long_message(1, 50, ARM, 0, 1, 0, 0, 0, 0, 0, 0))
    assert [m for m in new if m.get_type() == "COMMAND_ACK"] == []
    assert pair.result(ARM, 1, target=0) == ACCEPTED  # broadcast is for us
    # setpoints for another system do not start an offboard stream
    for _ in range(30):
        pair.run(0.05)
        pair.setpoint(pos=(0, 0, -5), target=9)
    assert pair.result(mavlink.MAV_CMD_DO_SET_MODE, 1, 6) == DENIED


def test_command_int_is_handled_like_command_long():
    pair = Pair("px4", "copter")
    new = pair.send(mavlink.MAVLink_command_int_message(1, 1, 0, ARM, 0, 0, 1, 0, 0, 0, 0, 0, 0))
    assert [m.result for m in new if m.get_type() == "COMMAND_ACK"] == [ACCEPTED]
    new = pair.send(mavlink.MAVLink_command_int_message(1, 1, 0, 4242, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    assert [m.result for m in new if m.get_type() == "COMMAND_ACK"] == [UNSUPPORTED]


def _frame_with_unknown_id(msgid: int) -> bytes:
    payload = b"\x01\x02\x03"
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, 0, 255, 190, msgid & 0xFFFF, msgid >> 16)
    return header + payload + b"\x00\x00"


@settings(max_examples=60, deadline=None)
@given(junk=st.binary(min_size=0, max_size=600))
def test_random_bytes_never_break_it(junk):
    pair = Pair("px4", "copter")
    pair.feed(junk)
    pair.feed(b"\x00" * 300)  # whatever half-frame the junk began is flushed by a CRC failure
    assert pair.result(ARM, 1) == ACCEPTED


def test_truncated_frames_and_unknown_ids_are_dropped():
    pair = Pair("px4", "copter")
    frame = mavlink.MAVLink_command_long_message(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0).pack(pair.mav)
    for cut in (1, 5, 10, len(frame) - 1):
        pair.feed(frame[:cut])
        pair.feed(b"\x00" * 300)
    assert not pair.ap.armed
    pair.feed(_frame_with_unknown_id(0xABCDE) + _frame_with_unknown_id(60000))
    pair.feed(mavlink.MAVLink_v2_extension_message(0, 1, 1, 999, b"\x00" * 249).pack(pair.mav))
    assert pair.result(ARM, 1) == ACCEPTED
    assert pair.ap.codec.stats.bad_frames >= 4


@pytest.mark.parametrize("field", ["pos", "vel", "acc"])
def test_nan_in_a_used_setpoint_field_is_ignored_with_a_statustext(field):
    pair = Pair("px4", "copter")
    good = dict(pos=(1.0, 2.0, -3.0), vel=(0.5, 0.0, 0.0), acc=(0.0, 0.0, 0.0))
    bad = dict(good)
    bad[field] = (NAN, 0.0, 0.0)
    start = len(pair.received)
    for _ in range(5):
        pair.setpoint(**bad)
        pair.run(0.05)
    assert pair.ap._sp is None  # never taken
    assert pair.ap.ignored_setpoints == 5
    texts = pair.texts(start)
    assert len(texts) == 1 and "non-finite" in texts[0]  # said once, not five times
    # NaN in an ignored field is fine
    pair.setpoint(pos=good["pos"])
    assert pair.ap._sp is not None and pair.ap._sp.position_ne_m == (1.0, 2.0)


def test_type_mask_combinations_map_to_the_setpoint():
    pair = Pair("px4", "copter")
    pair.setpoint(vel=(1.0, 2.0, 0.5))
    sp = pair.ap._sp
    assert sp.position_ne_m is None and sp.velocity_ne_mps == (1.0, 2.0) and sp.v_down_mps == 0.5
    assert sp.accel_ne_mps2 is None and sp.down_m is None
    pair.setpoint(pos=(1.0, 2.0, -3.0), vel=(4.0, 5.0, 0.0), acc=(0.125, 0.25, 0.0), yaw=1.0)
    sp = pair.ap._sp
    assert (sp.position_ne_m, sp.down_m, sp.velocity_ne_mps, sp.accel_ne_mps2, sp.yaw_rad) == (
        (1.0, 2.0),
        -3.0,
        (4.0, 5.0),
        (0.125, 0.25),
        1.0,
    )
    pair.setpoint(acc=(0.5, 0.0, 0.0))
    assert pair.ap._sp.accel_ne_mps2 == (0.5, 0.0) and pair.ap._sp.velocity_ne_mps is None
    # a frame we do not fly is refused, not misread
    start = len(pair.received)
    pair.setpoint(pos=(9.0, 9.0, -9.0), frame=mavlink.MAV_FRAME_BODY_NED)
    assert pair.ap._sp.accel_ne_mps2 == (0.5, 0.0)
    assert any("frame" in t for t in pair.texts(start))


def test_geodesy_round_trip():
    home = Home(lat_deg=-33.9, lon_deg=151.2, alt_m=10.0)
    lat, lon, alt = global_from_local(home, 1234.0, -567.0, -20.0)
    assert alt == 30.0
    n, e = local_from_global(home, lat, lon)
    assert math.isclose(n, 1234.0, abs_tol=1e-6) and math.isclose(e, -567.0, abs_tol=1e-6)
    assert px4_custom_mode("OFFBOARD") == 6 << 16
