"""Pure tests of the link's peer table, the autopilot pin and the token buckets (issue 11)."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from companion.service._codec import MavlinkCodec
from companion.service._events import (
    CommandAckIn,
    CommandRequest,
    Heartbeat,
    HomePosition,
    LocalPosition,
)
from companion.service._peers import LinkGuard, Meta, PeerTable
from companion.service._ratelimit import PerSender, TokenBucket

AP = ("127.0.0.1", 14580)
EVIL = ("127.0.0.1", 40000)
HB_AP = Heartbeat(1, 1, 1, 12, 0x9D, 6 << 16, 4)  # a PX4 plane


def _hb_frame(sysid: int = 1, compid: int = 1, seq: int = 0) -> bytes:
    m = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    m.seq = seq
    return mavlink.MAVLink_heartbeat_message(1, 12, 0x9D, 6 << 16, 4, 3).pack(m)


def test_token_bucket_burst_then_rate() -> None:
    b = TokenBucket(5.0, 10.0)
    assert [b.take(0.0) for _ in range(12)] == [True] * 10 + [False] * 2
    assert b.dropped == 2
    assert b.take(0.1) is False  # 0.5 token
    assert b.take(0.2) is True  # 1.0 token after 0.2 s at 5/s
    assert [b.take(10.0) for _ in range(11)].count(True) == 10  # capped at the burst, not 50
    assert b.take(5.0) is False  # a clock that goes back adds nothing


def test_per_sender_buckets_are_independent_and_count_drops() -> None:
    lim: PerSender[str] = PerSender()
    assert sum(lim.allow("a", 0.0) for _ in range(20)) == 10
    assert sum(lim.allow("b", 0.0) for _ in range(3)) == 3
    assert lim.dropped == 10


def test_a_parser_per_peer_keeps_a_truncated_header_from_eating_the_autopilots_frames() -> None:
    codec = MavlinkCodec(system_id=1, component_id=191)
    table = PeerTable(codec.new_parser)
    evil = table.admit(EVIL, 0.0)
    ap = table.admit(AP, 0.0)
    assert evil is not None and ap is not None
    assert codec.decode_from(evil.parser, b"\xfd\xff") == []
    got = codec.decode_from(ap.parser, _hb_frame())
    assert [type(e).__name__ for e, _ in got] == ["Heartbeat"]
    # the shared parser of old: the same bytes through one parser lose the heartbeat
    shared = codec.new_parser()
    assert codec.decode_from(shared, b"\xfd\xff") == []
    assert [e for e, _ in codec.decode_from(shared, _hb_frame()) if isinstance(e, Heartbeat)] == []


def test_table_is_bounded_never_evicts_the_pinned_or_authenticated_and_counts_refusals() -> None:
    codec = MavlinkCodec(system_id=1, component_id=191)
    forgotten: list[object] = []
    table = PeerTable(codec.new_parser, max_peers=3, idle_s=2.0, on_forget=forgotten.append)
    assert table.admit(AP, 0.0) is not None
    table.pin(AP)
    gcs = table.admit(("127.0.0.1", 1), 0.0)
    assert gcs is not None
    gcs.authenticated = True
    for port in (2, 3):
        assert table.admit(("127.0.0.1", port), 0.0) is not None
    assert table.admit(("127.0.0.1", 4), 1.0) is None  # full, nobody idle
    assert table.counters.peers_refused == 1
    assert table.admit(("127.0.0.1", 4), 10.0) is not None  # port 2 idle and unauthenticated: evicted
    assert forgotten == [("127.0.0.1", 2)]
    for t in range(20, 60, 3):  # more new ports: the autopilot and the GCS stay
        table.admit(("127.0.0.1", 100 + t), float(t))
    assert AP in table.peers and ("127.0.0.1", 1) in table.peers
    assert len(table.peers) <= 4


def test_input_budget_drops_a_flood_unparsed_but_never_the_pinned_autopilot() -> None:
    codec = MavlinkCodec(system_id=1, component_id=191)
    table = PeerTable(codec.new_parser, input_rate_per_s=100.0, input_burst=50.0)
    table.admit(AP, 0.0)
    table.pin(AP)
    assert sum(table.admit(EVIL, 0.0) is not None for _ in range(200)) == 50
    assert table.counters.input_dropped == 150
    assert all(table.admit(AP, 0.0) is not None for _ in range(5000))
    gcs = table.admit(("127.0.0.1", 2), 0.0)
    assert gcs is not None and table.authenticate(gcs) and not table.authenticate(gcs)
    assert sum(table.admit(("127.0.0.1", 2), 0.0) is not None for _ in range(2000)) == 1000  # authenticated: 10x


def test_pin_is_the_first_autopilot_heartbeat_and_state_is_accepted_only_from_it() -> None:
    g = LinkGuard()
    pos = LocalPosition(1, 100, (0.0, 0.0, -50.0), (20.0, 0.0, 0.0))
    assert g.check(pos, Meta(1, 1), AP) is not None  # nothing pinned yet
    gcs_hb = Heartbeat(255, 190, 6, 8, 0, 0, 4)
    assert g.check(gcs_hb, Meta(255, 190), EVIL) is None and g.pin is None  # a GCS never pins
    assert g.check(HB_AP, Meta(1, 1), AP) is None
    assert g.pin is not None and (g.pin.address, g.pin.system_id, g.pin.component_id) == (AP, 1, 1)
    assert g.check(pos, Meta(1, 1), AP) is None
    for ev in (HB_AP, pos, HomePosition(1, 10.0, 10.0, 0.0), CommandAckIn(1, 176, 0, 1, 42, 190)):
        assert g.check(ev, Meta(1, 1), EVIL) is not None  # the same ids from another address
        assert g.check(ev, Meta(1, 2), AP) is not None  # another component at the autopilot's address
    assert g.counters.spoofed_state == 8
    assert g.check(HB_AP, Meta(2, 1), EVIL) is None  # another vehicle: the core ignores it; no re-pin
    assert g.pin.address == AP


def test_configured_system_id_pins_only_that_system() -> None:
    g = LinkGuard(system_id=7)
    assert g.check(HB_AP, Meta(1, 1), EVIL) is None and g.pin is None
    assert g.check(HB_AP, Meta(7, 1), AP) is None and g.pin is not None and g.pin.system_id == 7


def test_with_a_key_commands_must_be_signed_and_with_require_signed_the_autopilot_too() -> None:
    cmd = CommandRequest(255, 190, 1, 191, 34, (500.0, 20.0, 0.0, 0.0, 0.0, 0.0, 100.0))
    g = LinkGuard(signing=True)
    assert g.check(cmd, Meta(255, 190, signed=False), EVIL) is not None
    assert g.check(cmd, Meta(255, 190, signed=True), EVIL) is None
    assert g.counters.unsigned_dropped == 1
    strict = LinkGuard(signing=True, require_signed=True)
    assert strict.check(HB_AP, Meta(1, 1, signed=False), AP) is not None and strict.pin is None
    assert strict.check(HB_AP, Meta(1, 1, signed=True), AP) is None and strict.pin is not None
    pos = LocalPosition(1, 100, (0.0, 0.0, -50.0), (20.0, 0.0, 0.0))
    assert strict.check(pos, Meta(1, 1, signed=False), AP) is not None
    assert strict.check(pos, Meta(1, 1, signed=True), AP) is None
