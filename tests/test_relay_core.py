"""The relay's pure fault model: framing, the per-frame decision, the queue and its counters (no sockets)."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2

from companion.errors import ConfigError
from sitl_bridge._relay_core import (
    LANES,
    Chunk,
    FaultConfig,
    FrameSplitter,
    Outage,
    RelayCore,
    corrupt,
    corruptible_span,
    split_datagram,
)

# no per-example deadline: a busy 2-core machine must not turn into a flaky failure
relaxed = settings(deadline=None, suppress_health_check=[HealthCheck.too_slow])

# -- frame builders --------------------------------------------------------------------------------------


def raw_frame(version: int, payload: bytes, *, signed: bool = False, tag: int = 0) -> bytes:
    """A frame with a valid header and arbitrary (not CRC-checked) payload; ``tag`` goes in seq/msgid."""
    if version == 1:
        return bytes([0xFE, len(payload), tag & 0xFF, 1, 1, 0]) + payload + b"\x00\x00"
    header = bytes([0xFD, len(payload), 1 if signed else 0, 0, tag & 0xFF, 1, 1]) + struct.pack("<I", tag)[:3]
    return header + payload + b"\x00\x00" + (bytes(13) if signed else b"")


frames_st = st.builds(
    raw_frame,
    st.sampled_from([1, 2]),
    st.binary(max_size=255),
    signed=st.booleans(),
    tag=st.integers(0, 2**24 - 1),
)
# bytes that cannot be taken for a start byte, so that junk never swallows a following frame
junk_st = st.binary(min_size=1, max_size=20).map(lambda b: bytes(x for x in b if x not in (0xFD, 0xFE)) or b"\x00")


def heartbeat(index: int, *, version: int = 2, signed: bool = False) -> bytes:
    """A real HEARTBEAT whose custom_mode carries ``index``."""
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    if signed:
        mav.signing.secret_key = bytes(range(32))
        mav.signing.sign_outgoing = True
        mav.signing.timestamp = 1
    msg = mav.heartbeat_encode(2, 12, 0x81, index, 4)
    return msg.pack(mav, force_mavlink1=(version == 1))


def frame_chunks(frames: list[bytes]) -> list[Chunk]:
    return [Chunk(f, True) for f in frames]


def run_core(config: FaultConfig, frames: list[bytes], dt_s: float = 0.001, lane: str = "a_to_b"):
    """Push ``frames`` dt_s apart; return (core, deliveries in delivery order, receive times)."""
    core = RelayCore(config)
    out = []
    times = []
    for i, f in enumerate(frames):
        now_s = i * dt_s
        times.append(now_s)
        core.push(lane, Chunk(f, True), now_s)  # type: ignore[arg-type]
        out += core.pop_due(now_s)
    out += core.pop_due(math.inf)
    return core, out, times


# -- framing ---------------------------------------------------------------------------------------------


@relaxed
@given(st.lists(st.one_of(frames_st.map(lambda f: (f, True)), junk_st.map(lambda j: (j, False))), max_size=30))
def test_split_datagram_recovers_frames_and_junk(units):
    # merge adjacent junk: the splitter cannot know where one run of junk ends and the next begins
    expected: list[Chunk] = []
    for data, is_frame in units:
        if not is_frame and expected and not expected[-1].is_frame:
            expected[-1] = Chunk(expected[-1].data + data, False)
        else:
            expected.append(Chunk(data, is_frame))
    assert split_datagram(b"".join(d for d, _ in units)) == expected


@relaxed
@given(st.lists(frames_st, max_size=20), st.lists(st.integers(1, 300), max_size=40))
def test_stream_splitting_does_not_depend_on_read_boundaries(frames, cuts):
    stream = b"".join(frames)
    splitter = FrameSplitter()
    got: list[Chunk] = []
    pos = 0
    for n in cuts:
        got += splitter.feed(stream[pos : pos + n])
        pos += n
    got += splitter.feed(stream[pos:])
    assert got == frame_chunks(frames)
    assert splitter.pending == 0
    assert splitter.flush() == []


@relaxed
@given(st.binary(max_size=600))
def test_splitting_never_loses_or_invents_bytes(data):
    assert b"".join(c.data for c in split_datagram(data)) == data


def test_a_frame_cut_short_by_the_datagram_travels_as_junk():
    hb = heartbeat(1)
    assert split_datagram(hb + hb[:7]) == [Chunk(hb, True), Chunk(hb[:7], False)]


def test_real_v1_v2_and_signed_frames_are_split_whole():
    frames = [heartbeat(1, version=1), heartbeat(2), heartbeat(3, signed=True)]
    assert len(frames[2]) == len(frames[1]) + 13
    assert split_datagram(b"".join(frames)) == frame_chunks(frames)


# -- configuration ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"loss_p": 1.5}, "loss_p"),
        ({"dup_p": -0.1}, "dup_p"),
        ({"reorder_p": math.nan}, "reorder_p"),
        ({"corrupt_p": 2.0}, "corrupt_p"),
        ({"delay_ms": -1.0}, "delay_ms"),
        ({"jitter_ms": math.inf}, "jitter_ms"),
        ({"reorder_hold_ms": 0.0}, "reorder_hold_ms"),
        ({"seed": 1.5}, "seed"),
    ],
)
def test_bad_fault_config_names_the_field(kwargs, field):
    with pytest.raises(ConfigError) as err:
        FaultConfig(**kwargs)
    assert err.value.field == field


@pytest.mark.parametrize(
    ("start_s", "length_s", "field"), [(-1.0, 1.0, "outage.start_s"), (1.0, 0.0, "outage.length_s")]
)
def test_bad_outage_names_the_field(start_s, length_s, field):
    with pytest.raises(ConfigError) as err:
        Outage(start_s, length_s)
    assert err.value.field == field


# -- the fault model -------------------------------------------------------------------------------------

configs_st = st.builds(
    FaultConfig,
    loss_p=st.floats(0, 1),
    delay_ms=st.floats(0, 100),
    jitter_ms=st.floats(0, 100),
    dup_p=st.floats(0, 1),
    reorder_p=st.floats(0, 1),
    corrupt_p=st.floats(0, 1),
    outages=st.lists(st.builds(Outage, st.floats(0, 0.2), st.floats(0.001, 0.1)), max_size=2).map(tuple),
    seed=st.integers(0, 2**32),
)


@relaxed
@given(
    st.lists(st.tuples(st.sampled_from(LANES), st.lists(frames_st, min_size=1, max_size=3), st.floats(0, 0.01))),
    st.integers(0, 2**32),
)
def test_with_no_faults_the_relay_is_the_identity(pushes, seed):
    core = RelayCore(FaultConfig(seed=seed))
    now_s = 0.0
    for lane, frames, dt_s in pushes:
        now_s += dt_s
        core.push_datagram(lane, b"".join(frames), now_s)
        out = core.pop_due(now_s)
        assert [(d.lane, d.data) for d in out] == [(lane, f) for f in frames]
        assert all(d.deliver_at_s == now_s for d in out)
        assert core.next_due_s() is None
    for lane in LANES:
        s = core.stats(lane)
        assert s.received == s.delivered == sum(len(f) for ln, f, _ in pushes if ln == lane)
        assert s.dropped == s.corrupted == s.duplicated == s.reordered == 0


@relaxed
@given(configs_st, st.lists(frames_st, max_size=60), st.floats(0, 0.01))
def test_every_frame_is_accounted_for(config, frames, dt_s):
    core, out, _ = run_core(config, frames, dt_s)
    s = core.stats("a_to_b")
    assert s.received == len(frames)
    assert s.held == 0
    assert s.delivered + s.dropped == s.received + s.duplicated
    assert len(out) == s.delivered
    assert sum(len(d.data) for d in out) == s.delivered_bytes
    assert s.reordered <= s.delivered
    assert s.corrupted <= s.delivered
    assert core.stats("b_to_a") == type(s)()  # the other lane saw nothing
    assert [d.deliver_at_s for d in out] == sorted(d.deliver_at_s for d in out)


@relaxed
@given(configs_st, st.lists(frames_st, max_size=40), st.floats(0, 0.01))
def test_the_accounting_holds_after_every_step(config, frames, dt_s):
    core = RelayCore(config)
    for i, f in enumerate(frames):
        core.push("a_to_b", Chunk(f, True), i * dt_s)
        core.pop_due(i * dt_s)
        s = core.stats("a_to_b")
        assert s.delivered + s.dropped + s.held == s.received + s.duplicated
        assert s.held in (0, 1, 2)


@relaxed
@given(configs_st, st.lists(frames_st, max_size=40))
def test_the_same_seed_gives_the_same_deliveries(config, frames):
    assert run_core(config, frames)[1] == run_core(config, frames)[1]


@relaxed
@given(st.floats(0, 1), st.floats(0, 1), st.integers(0, 2**32))
def test_more_loss_drops_a_superset_of_frames(p1, p2, seed):
    low, high = sorted((p1, p2))
    frames = [heartbeat(i) for i in range(200)]

    def delivered(p: float) -> set[bytes]:
        return {d.data for d in run_core(FaultConfig(loss_p=p, seed=seed), frames)[1]}

    assert delivered(high) <= delivered(low)


@relaxed
@given(st.floats(0, 200), st.floats(0, 200), st.integers(0, 2**32))
def test_delay_is_between_delay_and_delay_plus_jitter(delay_ms, jitter_ms, seed):
    frames = [heartbeat(i) for i in range(50)]
    _, out, times = run_core(FaultConfig(delay_ms=delay_ms, jitter_ms=jitter_ms, seed=seed), frames)
    sent_at = dict(zip(frames, times, strict=True))
    for d in out:
        delay_s = d.deliver_at_s - sent_at[d.data]
        assert delay_ms / 1e3 - 1e-9 <= delay_s <= (delay_ms + jitter_ms) / 1e3 + 1e-9


def test_loss_duplication_and_jitter_statistics_match_what_was_asked():
    n = 20000
    frames = [heartbeat(i) for i in range(n)]
    config = FaultConfig(loss_p=0.25, dup_p=0.1, delay_ms=10, jitter_ms=20, seed=7)
    core, out, times = run_core(config, frames)
    s = core.stats("a_to_b")
    kept = n - s.dropped_loss
    assert abs(s.dropped_loss / n - 0.25) < 4 * math.sqrt(0.25 * 0.75 / n)
    assert abs(s.duplicated / kept - 0.1) < 4 * math.sqrt(0.1 * 0.9 / kept)
    sent_at = dict(zip(frames, times, strict=True))
    first = {}
    for d in out:
        first.setdefault(d.data, d.deliver_at_s - sent_at[d.data])
    delays_ms = [1e3 * v for v in first.values()]
    mean_ms = sum(delays_ms) / len(delays_ms)
    # uniform on [10, 30): mean 20, standard deviation 20/sqrt(12)
    assert abs(mean_ms - 20.0) < 4 * (20 / math.sqrt(12)) / math.sqrt(len(delays_ms))


def test_outage_drops_everything_received_in_the_window_or_due_in_it():
    # binary fractions, so that the window's edges are exact
    config = FaultConfig(delay_ms=7.8125, outages=(Outage(0.125, 0.0625),))
    frames = [heartbeat(i) for i in range(300)]
    _, out, times = run_core(config, frames, dt_s=2**-10)
    got = {d.data for d in out}
    for f, t_s in zip(frames, times, strict=True):
        # lost exactly when the frame's flight [t, t + 7.8125 ms] meets [0.125, 0.1875)
        assert (f in got) == (t_s + 0.0078125 < 0.125 or t_s >= 0.1875)
    assert len(got) < len(frames) - 60


@relaxed
@given(
    st.floats(0, 1),
    st.floats(0, 1),
    st.floats(0, 50),
    st.floats(0, 50),
    st.lists(st.builds(Outage, st.floats(0, 0.3), st.floats(0.001, 0.1)), min_size=1, max_size=3).map(tuple),
    st.integers(0, 2**32),
)
def test_nothing_is_in_flight_during_an_outage(dup_p, reorder_p, delay_ms, jitter_ms, outages, seed):
    """Duplicates and held (reordered) frames too: no delivery's flight meets an outage window."""
    config = FaultConfig(
        dup_p=dup_p, reorder_p=reorder_p, delay_ms=delay_ms, jitter_ms=jitter_ms, outages=outages, seed=seed
    )
    frames = [heartbeat(i) for i in range(200)]
    core, out, times = run_core(config, frames, dt_s=0.002)
    received_at = dict(zip(frames, times, strict=True))
    for d in out:
        assert not config.in_outage(received_at[d.data], d.deliver_at_s)
    s = core.stats("a_to_b")
    assert s.delivered + s.dropped == s.received + s.duplicated


def test_a_held_frame_released_into_an_outage_is_dropped():
    core = RelayCore(FaultConfig(reorder_p=1.0, reorder_hold_ms=50, outages=(Outage(0.5, 0.1),)))
    core.push("a_to_b", Chunk(heartbeat(0), True), 0.46)  # held until 0.51, inside the window
    assert core.pop_due(1.0) == []
    s = core.stats("a_to_b")
    assert s.dropped_outage == 1 and s.delivered == 0 and s.held == 0


def test_reorder_swaps_a_frame_with_the_next_one():
    frames = [heartbeat(i) for i in range(6)]
    core, out, _ = run_core(FaultConfig(reorder_p=1.0), frames)
    order = [frames.index(d.data) for d in out]
    assert order == [1, 0, 3, 2, 5, 4]
    assert core.stats("a_to_b").reordered == 3


def test_a_held_frame_with_no_follower_is_released_after_the_hold():
    core = RelayCore(FaultConfig(reorder_p=1.0, reorder_hold_ms=40))
    core.push("a_to_b", Chunk(heartbeat(0), True), 1.0)
    assert core.pop_due(1.0) == []
    assert core.stats("a_to_b").held == 1
    assert core.next_due_s() == pytest.approx(1.04)
    assert core.pop_due(1.039) == []
    (d,) = core.pop_due(1.04)
    assert d.data == heartbeat(0)
    assert core.stats("a_to_b").reordered == 0
    assert core.next_due_s() is None


def test_lanes_have_independent_random_streams():
    frames = [heartbeat(i) for i in range(300)]
    config = FaultConfig(loss_p=0.5, seed=3)
    alone = run_core(config, frames, lane="a_to_b")[1]
    core = RelayCore(config)
    for i, f in enumerate(frames):
        core.push("b_to_a", Chunk(f, True), i * 0.001)  # traffic the other way must not change a_to_b
        core.push("a_to_b", Chunk(f, True), i * 0.001)
    mixed = [d.data for d in core.pop_due(math.inf) if d.lane == "a_to_b"]
    assert mixed == [d.data for d in alone]


# -- corruption ------------------------------------------------------------------------------------------


def parse_all(data: bytes):
    receiver = mavlink2.MAVLink(None)
    receiver.robust_parsing = True
    return receiver.parse_buffer(data) or []


@relaxed
@given(
    st.integers(0, 2**32 - 1),
    st.sampled_from([(1, False), (2, False), (2, True)]),
    st.floats(0, 1, exclude_max=True),
    st.integers(1, 255),
)
def test_corrupting_one_byte_is_always_caught_by_the_receivers_crc(index, kind, position_u, mask):
    version, signed = kind
    frame = heartbeat(index, version=version, signed=signed)
    (good,) = parse_all(frame)
    assert good.get_type() == "HEARTBEAT"
    bad = corrupt(Chunk(frame, True), position_u, mask)
    diff = [i for i in range(len(frame)) if frame[i] != bad[i]]
    lo, hi = corruptible_span(Chunk(frame, True))
    assert len(diff) == 1 and lo <= diff[0] < hi
    msgs = parse_all(bad + frame)  # the parser must also stay in step for the next frame
    assert [m.get_type() for m in msgs] == ["BAD_DATA", "HEARTBEAT"]
    assert "invalid MAVLink CRC" in msgs[0].reason


def test_a_duplicate_is_a_second_transmission_with_its_own_corruption():
    n = 2000
    frames = [heartbeat(i) for i in range(n)]
    core, out, _ = run_core(FaultConfig(dup_p=1.0, corrupt_p=0.5, seed=12), frames)
    s = core.stats("a_to_b")
    assert s.duplicated == n and s.delivered == 2 * n
    # no delay: frame i's two copies are deliveries 2i and 2i + 1
    bad = [(out[2 * i].data != f, out[2 * i + 1].data != f) for i, f in enumerate(frames)]
    assert s.corrupted == sum(a + b for a, b in bad)
    # independent draws: both copies bad for about a quarter of the frames, just one for about half
    assert abs(sum(a and b for a, b in bad) / n - 0.25) < 4 * math.sqrt(0.25 * 0.75 / n)
    assert abs(sum(a != b for a, b in bad) / n - 0.5) < 4 * math.sqrt(0.5 * 0.5 / n)


def test_corrupted_frames_are_counted_and_differ_from_the_original():
    frames = [heartbeat(i) for i in range(2000)]
    core, out, _ = run_core(FaultConfig(corrupt_p=0.3, seed=11), frames)
    s = core.stats("a_to_b")
    originals = set(frames)
    changed = sum(d.data not in originals for d in out)
    assert changed == s.corrupted
    assert abs(s.corrupted / 2000 - 0.3) < 4 * math.sqrt(0.3 * 0.7 / 2000)
