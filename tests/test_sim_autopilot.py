"""Autopilot behaviour through the in-memory pair: PX4 offboard entry and loss, ArduPilot GUIDED and GUID_TIMEOUT,
plane take-off / loiter / orbit, and setpoint tracking of a 500 m circle fed over MAVLink at 20 Hz (item 6)."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink
from sim_helpers import NAN, Pair

from companion.dynamics import DEFAULT_THESIS_LIMITS

ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
SET_MODE = mavlink.MAV_CMD_DO_SET_MODE
TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF
ACCEPTED, DENIED = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED


def test_px4_offboard_needs_a_fresh_setpoint_then_falls_back_when_they_stop():
    # PX4 commander (offboardCheck.cpp): OFFBOARD is available while the last setpoint is younger than
    # COM_OF_LOSS_T (1 s); no minimum stream length
    pair = Pair("px4", "copter")
    pair.px4_airborne(20.0)
    hold = (0.0, 0.0, -20.0)
    assert pair.result(SET_MODE, 129, 6) == DENIED  # no setpoints yet
    pair.setpoint(pos=hold)
    pair.run(1.2)
    assert pair.result(SET_MODE, 129, 6) == DENIED  # the only one is older than COM_OF_LOSS_T
    assert pair.ap.mode == "AUTO.LOITER"
    pair.setpoint(pos=hold)
    assert pair.result(SET_MODE, 129, 6) == ACCEPTED  # one fresh setpoint is enough
    assert pair.ap.mode == "OFFBOARD"
    start = len(pair.received)
    pair.run(1.0, each=lambda t: pair.setpoint(pos=(10.0, 0.0, -20.0)))
    assert [hb.custom_mode for hb in pair.since(start, "HEARTBEAT")][-1] == 6 << 16
    # stream stops: still OFFBOARD within COM_OF_LOSS_T (1 s), AUTO.LOITER after, with a STATUSTEXT
    start = len(pair.received)
    pair.run(0.9)
    assert pair.ap.mode == "OFFBOARD"
    pair.run(0.3)
    assert pair.ap.mode == "AUTO.LOITER"
    assert any("offboard" in t.lower() for t in pair.texts(start))
    # the hold is where it was, not a jump back
    here = pair.ap.state.position_ned_m
    pair.run(20.0)
    assert math.dist(pair.ap.state.position_ned_m, here) < 3.0


def test_px4_com_of_loss_t_is_a_parameter():
    pair = Pair("px4", "copter")
    pair.px4_airborne(10.0)
    pair.send(mavlink.MAVLink_param_set_message(1, 1, b"COM_OF_LOSS_T", 3.0, mavlink.MAV_PARAM_TYPE_REAL32))
    pair.run(1.2, each=lambda t: pair.setpoint(pos=(0, 0, -10)))
    assert pair.result(SET_MODE, 129, 6) == ACCEPTED
    pair.run(2.5)
    assert pair.ap.mode == "OFFBOARD"
    pair.run(1.0)
    assert pair.ap.mode == "AUTO.LOITER"


def test_px4_copter_takeoff_hold_land_disarm():
    pair = Pair("px4", "copter")
    assert pair.result(TAKEOFF, NAN, 0, 0, NAN, NAN, NAN, 500.0) == DENIED  # not armed
    pair.px4_airborne(12.0)
    pair.run(1.0)
    ext = pair.since(0, "EXTENDED_SYS_STATE")[-1]
    assert ext.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
    assert pair.result(ARM, 0) == DENIED  # no disarming in the air
    assert pair.result(mavlink.MAV_CMD_NAV_LAND) == ACCEPTED
    assert pair.ap.mode == "AUTO.LAND"
    pair.run(30.0)
    assert pair.ap.state.landed and not pair.ap.armed
    assert "Landing detected" in pair.texts()


def test_px4_plane_takes_off_above_v_min_and_loiters_about_its_position():
    pair = Pair("px4", "plane")
    pair.px4_airborne(60.0)
    assert pair.ap.state.airspeed_mps >= DEFAULT_THESIS_LIMITS.v_min_mps
    centre_guess = pair.ap.state.position_ned_m[:2]
    speeds, dists = [], []

    def watch(t):
        s = pair.ap.state
        speeds.append(s.airspeed_mps)
        dists.append(math.dist(s.position_ned_m[:2], centre_guess))

    pair.run(200.0, every_s=0.5, each=watch)
    assert min(speeds) >= DEFAULT_THESIS_LIMITS.v_min_mps - 1e-6
    radius = pair.ap.vcfg.loiter_radius_m
    assert max(dists) <= 2 * radius + 10.0  # a circle through where the hold began
    assert pair.ap.state.altitude_m == pytest.approx(60.0, abs=1.0)


def test_px4_plane_orbit_flies_the_circle_and_refuses_one_too_tight():
    pair = Pair("px4", "plane")
    pair.px4_airborne(60.0)
    n, e, _ = pair.ap.state.position_ned_m
    centre = (n + 1500.0, e)
    home = pair.ap.home
    lat = home.lat_deg + math.degrees(centre[0] / 6378137.0)
    lon = home.lon_deg + math.degrees(centre[1] / (6378137.0 * math.cos(math.radians(home.lat_deg))))
    orbit = mavlink.MAV_CMD_DO_ORBIT
    assert pair.result(orbit, 200.0, 25.0, 0, 1, lat, lon, home.alt_m + 60.0) == DENIED  # < r_min
    assert pair.ap.mode == "AUTO.LOITER"
    assert pair.result(orbit, -700.0, 25.0, 0, 1, lat, lon, home.alt_m + 60.0) == ACCEPTED
    assert pair.ap.mode == "POSCTL.ORBIT"
    pair.run(250.0, every_s=0.5)
    errors = []

    def watch(t):
        s = pair.ap.state
        errors.append(abs(math.dist(s.position_ned_m[:2], centre) - 700.0))
        r = (s.position_ned_m[0] - centre[0], s.position_ned_m[1] - centre[1])
        v = s.velocity_ned_mps
        assert r[0] * v[1] - r[1] * v[0] < 0  # radius < 0: counter-clockwise

    pair.run(180.0, every_s=0.5, each=watch)
    assert max(errors) < 5.0


def test_item6_plane_tracks_a_500m_circle_fed_over_mavlink_at_20hz():
    """Thesis limits, PX4 offboard, pos+vel+acc setpoints at 20 Hz, one lap; no wind.

    The planner's setpoint pipeline, so the ideal tracker: PX4's own fixed-wing offboard (the default
    response) flies a time-indexed stream 5-9 m off, as the real one did (issue 12: 7.1 m on the first lap).
    """
    pair = Pair("px4", "plane", limits=DEFAULT_THESIS_LIMITS, response="ideal")
    pair.px4_airborne(80.0)
    s = pair.ap.state
    speed = 25.0
    vn, ve = s.velocity_ned_mps[:2]
    h = math.atan2(ve, vn)
    radius = 500.0
    # a cw circle tangent to the current velocity: centre 500 m to the right
    centre = (s.position_ned_m[0] - math.sin(h) * radius, s.position_ned_m[1] + math.cos(h) * radius)
    th0 = math.atan2(s.position_ned_m[1] - centre[1], s.position_ned_m[0] - centre[0])
    t0 = pair.t + 0.05
    w = speed / radius

    def ref(t):
        th = th0 + w * (t - t0)
        p = (centre[0] + radius * math.cos(th), centre[1] + radius * math.sin(th))
        v = (-speed * math.sin(th), speed * math.cos(th))
        a = (-speed * w * math.cos(th), -speed * w * math.sin(th))
        return p, v, a

    def feed(t):
        p, v, a = ref(max(t, t0))
        pair.setpoint(pos=(*p, -80.0), vel=(*v, 0.0), acc=(*a, 0.0))

    pair.run(1.05, each=feed)
    assert pair.result(SET_MODE, 129, 6) == ACCEPTED
    errors, flown, prev = [], 0.0, pair.ap.state.position_ned_m

    def feed_and_watch(t):
        nonlocal flown, prev
        feed(t)
        st = pair.ap.state
        errors.append(math.dist(st.position_ned_m[:2], ref(st.t_s)[0]))
        flown += math.dist(st.position_ned_m[:2], prev[:2])
        prev = st.position_ned_m

    lap_s = 2 * math.pi * radius / speed
    pair.run(lap_s, each=feed_and_watch)
    assert pair.ap.mode == "OFFBOARD"
    planned = speed * lap_s
    assert max(errors) < 5.0, max(errors)
    assert abs(flown - planned) / planned < 0.01
    assert abs(math.dist(pair.ap.state.position_ned_m[:2], centre) - radius) < 3.0


def test_ardupilot_copter_guided_takeoff_velocity_timeout_and_persistent_position():
    pair = Pair("ardupilot", "copter")
    assert pair.result(TAKEOFF, 0, 0, 0, 0, 0, 0, 10.0) == DENIED  # STABILIZE: takeoff needs GUIDED
    assert pair.result(SET_MODE, 1, 4) == ACCEPTED and pair.ap.mode == "GUIDED"
    assert pair.result(ARM, 1) == ACCEPTED
    assert pair.result(TAKEOFF, 0, 0, 0, 0, 0, 0, 10.0) == ACCEPTED
    pair.run(15.0)
    assert pair.ap.state.altitude_m == pytest.approx(10.0, abs=0.5)
    # a velocity target, sent once: flown for GUID_TIMEOUT (3 s), then the copter stops, still in GUIDED
    pair.setpoint(vel=(3.0, 0.0, 0.0))
    pair.run(2.5)
    assert pair.ap.state.velocity_ned_mps[0] > 2.0
    pair.run(4.0)
    assert pair.ap.mode == "GUIDED"
    assert pair.ap.guided_timeouts == 1
    assert abs(pair.ap.state.velocity_ned_mps[0]) < 0.5
    stopped = pair.ap.state.position_ned_m
    pair.run(5.0)
    assert math.dist(pair.ap.state.position_ned_m, stopped) < 2.0
    # a position target, sent once, persists: reached after far longer than GUID_TIMEOUT
    pair.setpoint(pos=(60.0, 40.0, -15.0))
    pair.run(40.0)
    assert math.dist(pair.ap.state.position_ned_m, (60.0, 40.0, -15.0)) < 0.5
    assert pair.ap.guided_timeouts == 1
    # outside GUIDED, targets are ignored
    assert pair.result(SET_MODE, 1, 5) == ACCEPTED  # LOITER
    pair.setpoint(pos=(0.0, 0.0, -15.0))
    pair.run(10.0)
    assert math.dist(pair.ap.state.position_ned_m, (60.0, 40.0, -15.0)) < 0.5


def test_ardupilot_plane_ignores_local_ned_setpoints_and_says_so_once():
    pair = Pair("ardupilot", "plane")
    assert pair.result(TAKEOFF, 0, 0, 0, 0, 0, 0, 50.0) == DENIED  # a mode on planes
    assert pair.result(ARM, 1) == ACCEPTED
    assert pair.result(SET_MODE, 1, 13) == ACCEPTED  # TAKEOFF mode
    pair.run(60.0)
    assert pair.ap.mode == "LOITER"
    assert pair.ap.state.altitude_m == pytest.approx(50.0, abs=1.0)
    assert pair.result(SET_MODE, 1, 15) == ACCEPTED  # GUIDED
    before = pair.ap._mode_guidance
    start = len(pair.received)
    pair.run(3.0, each=lambda t: pair.setpoint(pos=(0.0, 0.0, -50.0), vel=(0.0, -25.0, 0.0)))
    texts = [t for t in pair.texts(start) if "LOCAL_NED" in t]
    assert len(texts) == 1
    assert pair.ap._mode_guidance == before
    assert pair.ap.ignored_setpoints >= 50
    # SET_POSITION_TARGET_GLOBAL_INT: altitude only
    msg = mavlink.MAVLink_set_position_target_global_int_message(
        0, 1, 1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0b110111111000, 0, 0, 80.0, 0, 0, 0, 0, 0, 0, 0, 0
    )
    pair.send(msg)
    pair.run(30.0)
    assert pair.ap.state.altitude_m == pytest.approx(80.0, abs=1.0)


def test_ardupilot_plane_reposition_loiters_about_the_point():
    pair = Pair("ardupilot", "plane")
    pair.result(ARM, 1)
    pair.result(SET_MODE, 1, 13)
    pair.run(60.0)
    home = pair.ap.home
    lat = home.lat_deg + math.degrees(2000.0 / 6378137.0)
    new = pair.send(
        mavlink.MAVLink_command_int_message(
            1,
            1,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            mavlink.MAV_CMD_DO_REPOSITION,
            0,
            0,
            -1,
            0,
            650.0,
            0,
            round(lat * 1e7),
            round(home.lon_deg * 1e7),
            70.0,
        )
    )
    assert [m.result for m in new if m.get_type() == "COMMAND_ACK"] == [ACCEPTED]
    assert pair.ap.mode == "GUIDED"
    # the thesis plane banks at most 7.3 deg: L1 needs about 300 s to capture a 650 m loiter from LOITER's own
    pair.run(400.0, every_s=0.5)
    errs = []
    # ArduPlane's L1 loiters radius * EAS2TAS^2 (AP_L1_Control::loiter_radius; ISA density at 70 m above home)
    radius = 650.0 / (1.0 - 2.25577e-5 * (home.alt_m + 70.0)) ** 4.2559
    pair.run(
        150.0,
        every_s=0.5,
        each=lambda t: errs.append(abs(math.dist(pair.ap.state.position_ned_m[:2], (2000.0, 0.0)) - radius)),
    )
    assert max(errs) < 5.0
    assert pair.ap.state.altitude_m == pytest.approx(70.0, abs=1.0)


def test_orbit_by_command_int_in_the_local_frame():
    pair = Pair("px4", "copter")
    pair.px4_airborne(20.0)
    new = pair.send(
        mavlink.MAVLink_command_int_message(
            1,
            1,
            mavlink.MAV_FRAME_LOCAL_NED,
            mavlink.MAV_CMD_DO_ORBIT,
            0,
            0,
            30.0,
            4.0,
            0,
            1,
            round(100.0 * 1e4),
            round(-50.0 * 1e4),
            -25.0,
        )
    )  # centre (100, -50) m, 25 m up, radius 30 m cw
    assert [m.result for m in new if m.get_type() == "COMMAND_ACK"] == [ACCEPTED]
    assert pair.ap.mode == "POSCTL.ORBIT"
    pair.run(90.0, every_s=0.5)
    errs = []

    def watch(t):
        s = pair.ap.state
        errs.append(abs(math.dist(s.position_ned_m[:2], (100.0, -50.0)) - 30.0))
        r = (s.position_ned_m[0] - 100.0, s.position_ned_m[1] + 50.0)
        assert r[0] * s.velocity_ned_mps[1] - r[1] * s.velocity_ned_mps[0] > 0  # cw

    pair.run(30.0, every_s=0.5, each=watch)
    assert max(errs) < 1.0
    assert pair.ap.state.altitude_m == pytest.approx(25.0, abs=0.3)


@pytest.mark.parametrize(
    ("flavor", "start_takeoff"),
    [
        ("px4", lambda p: p.result(TAKEOFF, NAN, 0, 0, NAN, NAN, NAN, p.ap.home.alt_m + 60.0)),
        ("ardupilot", lambda p: p.result(SET_MODE, 1, 13)),  # ArduPlane TAKEOFF mode (number 13)
    ],
)
def test_plane_climbing_out_after_take_off_reports_landed_state_takeoff(flavor, start_takeoff):
    # issue 10 row 7: PX4 (EXTENDED_SYS_STATE.hpp) and ArduPlane (GCS_MAVLINK_Plane::landed_state) report TAKEOFF
    # while airborne in the take-off; ON_GROUND before it, IN_AIR once it is done
    pair = Pair(flavor, "plane")
    if flavor == "ardupilot":
        pair.send(mavlink.MAVLink_param_set_message(1, 1, b"TKOFF_ALT", 60.0, 9))
    assert pair.result(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACCEPTED
    start = len(pair.received)
    pair.run(1.5)
    assert {m.landed_state for m in pair.since(start, "EXTENDED_SYS_STATE")} == {mavlink.MAV_LANDED_STATE_ON_GROUND}
    assert start_takeoff(pair) == ACCEPTED
    seen = []
    for _ in range(60):
        start = len(pair.received)
        pair.run(1.0)
        seen += [(pair.ap.state.altitude_m, m.landed_state) for m in pair.since(start, "EXTENDED_SYS_STATE")]
        if pair.ap.mode in ("AUTO.LOITER", "LOITER"):
            break
    climbing = [state for alt, state in seen if 20.0 < alt < 55.0]
    assert climbing and set(climbing) == {mavlink.MAV_LANDED_STATE_TAKEOFF}
    start = len(pair.received)
    pair.run(2.5)
    assert {m.landed_state for m in pair.since(start, "EXTENDED_SYS_STATE")} == {mavlink.MAV_LANDED_STATE_IN_AIR}


def test_statustext_is_chunked_like_px4_and_cut_like_ardupilot():
    # PX4 (streams/STATUSTEXT.hpp): 50-character chunks sharing an id, chunk_seq 0, 1, ...; ArduPilot: one frame
    # of at most 50 characters. A denied OFFBOARD request says why in more than 50 characters.
    px4 = Pair("px4", "copter")
    px4.px4_airborne(20.0)
    start = len(px4.received)
    assert px4.result(SET_MODE, 129, 6) == DENIED
    frames = px4.since(start, "STATUSTEXT")
    reason = px4.ap.statustexts[-1].text
    assert len(reason) > 50
    assert [f.chunk_seq for f in frames] == list(range(len(frames))) and len(frames) == math.ceil(len(reason) / 50)
    assert len({f.id for f in frames}) == 1
    assert px4.texts(start) == [reason]
    ardu = Pair("ardupilot", "copter")
    start = len(ardu.received)
    assert ardu.result(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, 20.0) == DENIED  # not in GUIDED
    ardu.result(SET_MODE, 1, 99)  # no such mode
    frames = ardu.since(start, "STATUSTEXT")
    assert frames and all(len(f.text) <= 50 and f.chunk_seq == 0 for f in frames)
