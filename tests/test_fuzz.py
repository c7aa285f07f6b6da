"""`companion fuzz` (issue 13): 10,000 hostile frames at each of the service's and the simulator's sockets during a
lockstep flight, the generator, the checks, and the pure cores under generated frames (hypothesis).

Expected values come from MAVLink's definitions (common.xml: MAV_LANDED_STATE 0-4, message CRCs), the configured
limits, hand-computed geometry and docs/security.md's budgets, never from the code under test.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink
from sim_helpers import Pair

from companion.dynamics import VehicleLimits
from companion.errors import RemoteProtocolError
from companion.fuzz._checks import (
    DeliveredSetpoint,
    interval_stats_ms,
    memory_bounded,
    off_plan_m,
    rate_kept,
    setpoint_problem,
)
from companion.fuzz._frames import AUTOPILOT_SYSTEM_ID, GCS_SYSTEM_ID, KINDS, NON_FINITE, FrameMaker
from companion.service._codec import MavlinkCodec
from companion.service._config import ServiceConfig
from companion.service._core import CompanionCore
from companion.service._events import ExtendedSysState
from companion.service._peers import LinkGuard
from companion.service._schedule import CircleHold, Schedule
from companion.service._vehicle import VehicleState, on_extended_state
from sitl_bridge.autopilot import _COMMANDS

LIMITS = VehicleLimits(
    v_min_mps=0.0, v_max_mps=8.0, accel_body_x_mps2=(-2.0, 2.0), accel_body_y_mps2=(-2.0, 2.0), r_min_m=0.0
)


def _decode(data: bytes) -> list[mavlink.MAVLink_message]:
    p = mavlink.MAVLink(None)
    p.robust_parsing = True
    return [m for m in p.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]


# ---------------------------------------------------------------------------------------------- the real thing


def test_fuzz_10000_frames_at_each_socket_nothing_breaks(tmp_path):
    """The CLI as a user runs it: both processes live, every setpoint valid and on the plan, the rate kept."""
    out = tmp_path / "fuzz"
    proc = subprocess.run(
        [sys.executable, "-m", "companion", "fuzz", "--frames", "10000", "--seed", "1", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=400,
    )
    report = json.loads((out / "fuzz.json").read_text())
    assert proc.returncode == 0, (proc.stdout[-3000:], proc.stderr[-3000:])
    assert report["ok"] and all(report["checks"].values()), report["checks"]
    svc, sim = report["sent"]["service"], report["sent"]["sim"]
    assert svc["frames"] == 10_000 and sim["frames"] == 10_000
    # paced below the budgets of docs/security.md (50 and 500 datagrams/s): nothing dropped unparsed
    assert report["service_counters"]["input_dropped"] == 0
    assert svc["frames_reaching_parser"] == 10_000
    assert set(svc["by_kind"]) == {"random", "truncated", "oversized", "bad_crc", "valid", "command", "gcs_hostile",
                                   "spoof", "pinned"}  # fmt: skip
    # the frames reached the guard and the state machines, not only the parser
    c = report["service_counters"]
    assert c["spoofed_state"] > 0 and c["junk_datagrams"] > 0 and c["bad_frames"] > 0
    # one frame a datagram: lone HIL_SENSOR frames from the fuzz ports, which must not tick the clock
    assert c["foreign_ticks"] > 0
    assert sim["frames_decoded_by_simulator"] > 1000
    sp = report["setpoints"]
    assert sp["invalid"] == 0 and sp["checked"] >= 150  # baseline 5 s + fuzz + tail 2 s at 20 Hz
    assert report["setpoint_intervals"]["fuzz"]["max_ms"] == pytest.approx(50.0, abs=0.5)
    assert "fuzz: " in proc.stdout or "| check | result |" in proc.stdout


# ---------------------------------------------------------------------------------------------- the generator


def test_generator_is_reproducible_from_its_seed():
    a, b = FrameMaker(7), FrameMaker(7)
    assert [a.item(k).data for k in KINDS for _ in range(20)] == [b.item(k).data for k in KINDS for _ in range(20)]
    assert FrameMaker(8).item("valid").data != FrameMaker(7).item("valid").data


def test_valid_kinds_are_frames_with_good_crcs():
    fm = FrameMaker(3)
    for kind in ("valid", "command", "gcs_hostile", "spoof", "pinned", "sim_command"):
        for _ in range(200):
            data = fm.item(kind).data
            msgs = _decode(data)
            assert len(msgs) == 1, (kind, data.hex())


def test_broken_kinds_never_decode_as_what_they_were():
    fm = FrameMaker(4)
    for _ in range(300):
        t = fm.item("truncated").data
        assert not _decode(t)  # a cut frame is incomplete: no message
        bad = fm.item("bad_crc").data
        msgs = _decode(bad)
        # one flipped bit: a CRC failure, not this frame at all (flipped in the length or magic byte), or an id
        # no dialect knows (pymavlink returns UNKNOWN_<id> unchecked: there is no CRC extra byte to check with)
        assert all(m.get_msgbuf() != bad or m.get_type().startswith("UNKNOWN_") for m in msgs)


def test_oversized_frames_claim_more_than_the_message_holds():
    fm = FrameMaker(5)
    for _ in range(200):
        d = fm.item("oversized").data
        if d[0] != 0xFD or len(d) < 12:
            continue  # (the junk blob)
        msgid = d[7] | d[8] << 8 | d[9] << 16
        cls = mavlink.mavlink_map[msgid]
        assert d[1] > cls.unpacker.size or d[1] == cls.unpacker.size == 255
        assert len(d) == 10 + d[1] + 2


def test_commands_never_come_from_the_allowed_gcs_but_an_unflyable_orbit():
    fm = FrameMaker(6)
    for _ in range(300):
        (m,) = _decode(fm.item("command").data)
        assert m.get_srcSystem() != GCS_SYSTEM_ID
        (g,) = _decode(fm.item("gcs_hostile").data)
        assert g.get_srcSystem() == GCS_SYSTEM_ID and g.command == 34
        assert not math.isfinite(g.param1) or abs(g.param1) >= 0.99e12  # (1e12 in float32)


def test_spoof_and_pinned_claim_the_autopilot():
    fm = FrameMaker(7)
    for kind in ("spoof", "pinned"):
        for _ in range(100):
            (m,) = _decode(fm.item(kind).data)
            assert (m.get_srcSystem(), m.get_srcComponent()) == (AUTOPILOT_SYSTEM_ID, 1)


def test_pinned_state_carries_values_no_autopilot_sends():
    fm = FrameMaker(8)
    for _ in range(400):
        (m,) = _decode(fm.item("pinned").data)
        t = m.get_type()
        if t == "LOCAL_POSITION_NED":
            assert not all(math.isfinite(v) for v in (m.x, m.y, m.z, m.vx, m.vy, m.vz))
        elif t == "EXTENDED_SYS_STATE":
            assert m.landed_state > 4  # MAV_LANDED_STATE ends at 4 (LANDING)
        elif t == "HOME_POSITION":
            assert abs(m.latitude) > 900_000_000


def test_frames_addressed_to_the_simulator_cannot_be_obeyed():
    fm = FrameMaker(9, for_sim=True, sim_commands=frozenset(_COMMANDS))
    for _ in range(3000):
        for m in _decode(fm.item("valid").data) + _decode(fm.item("sim_command").data):
            if getattr(m, "target_system", None) not in (0, 1):
                continue
            assert m.get_type() not in ("SET_MODE", "SET_POSITION_TARGET_GLOBAL_INT")
            if m.get_type() in ("COMMAND_LONG", "COMMAND_INT"):
                assert m.command not in _COMMANDS
            elif m.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
                assert all(not math.isfinite(v) for v in (m.x, m.y, m.z, m.vx, m.vy, m.vz, m.afx, m.afy, m.afz))


# ---------------------------------------------------------------------------------------------- the checks


def _sp(p=(0.0, 0.0, -30.0), v=(0.0, 0.0, 0.0), a=(0.0, 0.0, 0.0), t=1.0):
    return DeliveredSetpoint(t, p, v, a)


def test_setpoint_problem_against_the_limits():
    assert setpoint_problem(_sp(v=(8.0, 0.0, 0.0)), LIMITS) is None
    assert "non-finite" in setpoint_problem(_sp(p=(math.nan, 0.0, -30.0)), LIMITS)
    assert "non-finite" in setpoint_problem(_sp(a=(0.0, math.inf, 0.0)), LIMITS)
    assert "speed" in setpoint_problem(_sp(v=(6.0, 6.0, 0.0)), LIMITS)  # 8.49 m/s > 8
    assert setpoint_problem(_sp(a=(2.0, 2.0, 0.0)), LIMITS) is None  # the box's corner: 2.83 m/s^2
    assert "acceleration" in setpoint_problem(_sp(a=(2.9, 0.0, 0.0)), LIMITS)


def test_off_plan_against_a_circle_by_hand():
    # a 50 m circle about (0, 150) flown cw at 5 m/s from phase 0 (north of the centre) at t = 0
    hold = CircleHold(0.0, (0.0, 150.0), 50.0, "cw", 0.0, 5.0, 5.0, 1.0, -30.0)
    sched = Schedule((0.0,), (hold,))
    # at t = 2 s it is 10 m of arc on: phase 0.2 rad, (50 cos 0.2, 150 + 50 sin 0.2)
    on = _sp(p=(50.0 * math.cos(0.2), 150.0 + 50.0 * math.sin(0.2), -30.0), t=2.0)
    assert off_plan_m(on, [sched]) < 0.05
    assert off_plan_m(_sp(p=(0.0, 150.0, -30.0), t=2.0), [sched]) == pytest.approx(50.0, abs=1.5)
    assert off_plan_m(on, []) == math.inf


def test_interval_and_rate_checks():
    stats = interval_stats_ms([0.0, 0.05, 0.10, 0.15])
    assert stats["p50_ms"] == pytest.approx(50.0) and stats["max_ms"] == pytest.approx(50.0)
    base = interval_stats_ms([i * 0.05 for i in range(100)])
    assert rate_kept(base, base, period_ms=50.0)
    gap = interval_stats_ms([*(i * 0.05 for i in range(50)), 2.55, 2.60])  # one setpoint missing: 100 ms
    assert not rate_kept(base, gap, period_ms=50.0)
    assert not rate_kept(base, interval_stats_ms([0.0]), period_ms=50.0)


def test_memory_bounded():
    assert memory_bounded([50_000] * 30)
    assert memory_bounded([50_000] * 10 + [54_000] * 20)  # + 4 MiB
    assert not memory_bounded([50_000] * 10 + [60_000] * 20)


# ---------------------------------------------------------------------------------------------- found by the fuzzer


def test_a_landed_state_outside_mav_landed_state_is_ignored():
    """Found by `companion fuzz` (pinned kind): EXTENDED_SYS_STATE with landed_state 5-255 from the autopilot was
    taken as "not flying" and the companion let go mid-air. common.xml's MAV_LANDED_STATE is 0-4."""
    flying = VehicleState(landed_state=2, position_ned_m=(0.0, 0.0, -30.0))
    for bad in (5, 17, 255):
        after = on_extended_state(flying, ExtendedSysState(1, bad))
        assert after.landed_state == 2 and after.airborne(altitude_min_m=5.0)
    assert on_extended_state(flying, ExtendedSysState(1, 1)).landed_state == 1  # ON_GROUND still counts


# ---------------------------------------------------------------------------------------------- pure cores


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), kinds=st.lists(st.sampled_from(KINDS), min_size=1, max_size=8))
def test_service_core_takes_any_generated_datagram(seed, kinds):
    """The service's path for one datagram (a peer's parser, the guard, the core) raises nothing but the
    documented RemoteProtocolError, whatever the generator makes."""
    codec = MavlinkCodec(system_id=1, component_id=191)
    guard = LinkGuard()
    core = CompanionCore(ServiceConfig(endpoint="udpout:127.0.0.1:14540", allowed_gcs_ids=(255,)))
    fm = FrameMaker(seed)
    parser = codec.new_parser()
    data = b"".join(fm.item(k).data for k in kinds)
    try:
        decoded = codec.decode_from(parser, data)
    except RemoteProtocolError:
        return
    for t, (ev, meta) in enumerate(decoded):
        if guard.check(ev, meta, ("127.0.0.1", 1)) is None:
            core.handle(ev, float(t))


@pytest.mark.parametrize("command", sorted(_COMMANDS))
def test_simulator_takes_hostile_values_in_every_command_it_implements(command):
    """The commands the fuzz run does not address to the flying simulator (it would obey valid ones, as PX4
    does): each with NaN, infinite and float32-extreme parameters and extreme integers, as COMMAND_LONG and
    COMMAND_INT, armed in the air. Nothing raises (the shell would count an internal error) and the state stays
    finite."""
    pair = Pair("px4", "copter")
    pair.feed(pair.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(pair.mav))
    pair.feed(pair.mav.command_long_encode(1, 1, 22, 0, 0, 0, 0, 0, 0, 0, 518.0).pack(pair.mav))
    pair.t = 10.0
    pair.ap.advance(pair.t)
    for values in (*((v,) * 7 for v in NON_FINITE), (3.4e38,) * 7, (-3.4e38,) * 7, (1.0, *NON_FINITE, 0, 0, 0)):
        long = pair.mav.command_long_encode(1, 1, command, 0, *values)
        ints = pair.mav.command_int_encode(1, 1, 6, command, 0, 0, *values[:4], -(2**31), 2**31 - 1, values[6])
        for msg in (long, ints):
            pair.feed(msg.pack(pair.mav))
            pair.t += 0.1
            pair.ap.advance(pair.t)
    s = pair.ap.state
    assert all(math.isfinite(x) for x in (*s.position_ned_m, *s.velocity_ned_mps))


class _FakeUdp:
    """The inner transport a lockstep follower wraps: ``fixed`` is the address it sends to (the simulator)."""

    fixed = ("127.0.0.1", 5000)

    def __init__(self) -> None:
        self.sent: list[bytes] = []
        self.on_bytes = None

    async def start(self, on_bytes, **kwargs) -> None:
        self.on_bytes = on_bytes

    def send(self, data: bytes) -> None:
        self.sent.append(data)

    async def close(self) -> None:
        pass


async def test_a_lockstep_tick_from_another_port_is_not_a_tick():
    """Found by `companion fuzz`: a HIL_SENSOR frame from any port moved the service's vehicle clock to its
    time_usec (an hour ahead: every staleness check fires). Only the simulator's ticks count."""
    import asyncio

    from companion.service._clock import LockstepFollower
    from sitl_bridge._lockstep import encode_tick

    clock = LockstepFollower(fallback_wall_s=0.05)
    inner = _FakeUdp()
    transport = clock.wrap(inner)
    got: list[bytes] = []
    await transport.start(lambda data, *peer: got.append(data), peer_aware=True)
    sim = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    forged = encode_tick(sim, 3_600_000_000)
    inner.on_bytes(forged, ("127.0.0.1", 6000))
    inner.on_bytes(encode_tick(sim, 20_000), inner.fixed)
    for _ in range(50):
        await asyncio.sleep(0.01)
        if got:
            break
    assert clock.now_s() == pytest.approx(0.02)
    assert clock.foreign_ticks == 1
    assert got == [forged]  # handed on as an ordinary frame (the peer table and the codec decide)
    await transport.close()


def test_the_simulator_keeps_a_bounded_number_of_statustext_senders():
    """Found by `companion fuzz` (the simulator's RSS grew ~1 MB over a million frames): one reassembly buffer
    was kept for every (link, system, component) that ever sent a STATUSTEXT, without bound."""
    from sitl_bridge.protocol import MAX_TEXT_SENDERS, MavlinkCodec

    codec = MavlinkCodec()
    mav = mavlink.MAVLink(None)
    for sysid in range(2, 250):
        for compid in range(0, 256, 16):
            mav.srcSystem, mav.srcComponent = sysid, compid
            codec.receive(mav.statustext_encode(6, b"hello", 7, 0).pack(mav), link="fuzzer")
    assert len(codec._texts) <= MAX_TEXT_SENDERS == 256  # 16 links x PX4's 16 remote components
