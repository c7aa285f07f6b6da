"""The executors inside the sans-I/O core: an ArduPlane is now flown (not refused), taken with a DO_REPOSITION to
the safe loiter point, streamed heading commands only in GUIDED, and handed back with its heading mode cleared on
every way out (stop, stale link, pilot). Scripted events and a hand-held clock, as in test_service_core."""

from __future__ import annotations

import math

import pytest
from test_service_core import Rig, acks

from companion.service import ControlState
from companion.service._core import StartPlanning
from companion.service._events import ParamValue, SendCommand, SendCommandInt, SendParamRequestRead, SendSetpoint


def commands(out: list, number: int) -> list:  # type: ignore[type-arg]
    return [o for o in out if isinstance(o, SendCommand | SendCommandInt) and o.command == number]


def ardu_plane_in_control() -> Rig:
    r = Rig(flavor="ardupilot", kind="plane")
    out = r.orbit()
    assert [a.result for a in acks(out)] == [0]  # no longer refused
    r.run(0.5)
    r.solve()
    out = r.run(1.5)
    (rep,) = commands(out, 192)  # the mode request is a DO_REPOSITION to the safe loiter point
    assert isinstance(rep, SendCommandInt) and rep.params[1] == 1.0 and rep.params[2] == 500.0
    assert commands(out, 43002) == []  # heading commands only once GUIDED shows
    assert not any(isinstance(o, SendSetpoint) for o in out)  # ArduPlane ignores LOCAL_NED: none sent
    r.heartbeat("GUIDED")
    assert r.core.state is ControlState.ACTIVE
    return r


def test_arduplane_is_flown_with_heading_commands_at_5_hz() -> None:
    r = ardu_plane_in_control()
    out = r.run(2.0)
    headings = commands(out, 43002)
    assert 9 <= len(headings) <= 11  # 5 Hz over 2 s of 20 Hz ticks
    assert all(h.params[0] == 0.0 and 0.0 <= h.params[1] < 360.0 for h in headings)
    assert len(commands(out, 43000)) == 1
    assert r.core.progress is not None and not math.isnan(r.core.progress.cross_track_m)
    assert "at 20.0 m/s" in " ".join(getattr(o, "text", "") for o in r.out)  # the plan says its speed


def test_stop_clears_the_heading_mode_then_asks_for_loiter() -> None:
    r = ardu_plane_in_control()
    r.run(1.0)
    out = r.core.stop(r.t, "stop requested")
    clear = commands(out, 43002)
    mode = commands(out, 176)
    assert [c.params[0] for c in clear] == [2.0]
    assert [m.params[1] for m in mode] == [12.0]  # ArduPlane LOITER (not ArduCopter's 5, FBWA on a plane)
    assert out.index(clear[0]) < out.index(mode[0])
    assert r.core.state is ControlState.IDLE


def test_a_stale_position_clears_the_heading_mode() -> None:
    r = ardu_plane_in_control()
    r.run(1.0)
    out = r.run(2.0, positions=False)
    assert r.core.state is ControlState.IDLE
    assert [c.params[0] for c in commands(out, 43002) if c.params[0] == 2.0] == [2.0]
    assert commands(out, 176) == []  # no mode command into a dead link: GUIDED loiters at the safe point


def test_the_pilot_taking_over_sends_nothing_but_the_clear() -> None:
    r = ardu_plane_in_control()
    r.run(1.0)
    out = r.heartbeat("FBWA")
    assert r.core.state is ControlState.IDLE
    assert [c.params[0] for c in commands(out, 43002)] == [2.0]  # harmless outside GUIDED (FAILED)
    assert commands(out, 176) == []


def test_a_px4_plane_is_planned_at_the_trim_airspeed_it_reads_from_the_autopilot() -> None:
    r = Rig()  # PX4 plane, thesis limits 20..30 m/s
    r.run(1.0)
    reqs = [o for o in r.core.on_heartbeat_timer(r.t) if isinstance(o, SendParamRequestRead)]
    trim = [o for o in reqs if o.param_id == "FW_AIRSPD_TRIM"]
    assert trim and trim[0].target_system == 1
    r.feed(ParamValue(1, "FW_AIRSPD_TRIM", 22.0, 9))
    r.feed(ParamValue(1, "NPFG_PERIOD", 10.0, 9))  # other parameters change nothing
    assert r.core.cruise_mps == 22.0
    assert not [
        o
        for o in r.core.on_heartbeat_timer(r.t)
        if isinstance(o, SendParamRequestRead) and o.param_id == "FW_AIRSPD_TRIM"
    ]  # answered
    r.orbit()
    r.run(0.5)
    job = next(o for o in reversed(r.out) if isinstance(o, StartPlanning))
    lim = job.scenario.limits
    assert (lim.v_min_mps, lim.v_max_mps) == (21.5, 22.5)  # a band round the trim: the speed it will fly
    assert job.scenario.start.speed_mps == pytest.approx(22.0)  # (it flies 20 now; the plan's geometry is what matters)
    r.solve()
    assert "at 22.0 m/s" in " ".join(getattr(o, "text", "") for o in r.out)


def test_param_value_and_request_cross_the_codec() -> None:
    from pymavlink.dialects.v20 import common as mavlink

    from companion.service._codec import MavlinkCodec

    codec = MavlinkCodec(system_id=1, component_id=191)
    data = codec.encode(SendParamRequestRead(1, 1, "FW_AIRSPD_TRIM"))
    peer = mavlink.MAVLink(None)
    (msg,) = peer.parse_buffer(data)
    assert msg.get_type() == "PARAM_REQUEST_READ" and msg.param_id == "FW_AIRSPD_TRIM" and msg.param_index == -1
    ap = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    frame = ap.param_value_encode(b"FW_AIRSPD_TRIM", 15.0, 9, 100, 3).pack(ap)
    assert codec.decode(bytes(frame)) == [ParamValue(1, "FW_AIRSPD_TRIM", 15.0, 9)]
