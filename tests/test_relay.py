"""The relay over real loopback sockets: measured faults against what was asked, both directions, TCP.

Each test sends a few thousand real HEARTBEATs (their custom_mode carries an index) through an in-process
:class:`sitl_bridge.relay.Relay` at a paced high rate and parses what arrives with pymavlink. Tolerances are
4 standard deviations of the binomial (or uniform) statistic; timing bounds are one-sided where the event
loop's lateness could only add.
"""

from __future__ import annotations

import asyncio
import itertools
import math
import statistics

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from sitl_bridge._relay_core import Chunk, RelayCore
from sitl_bridge.relay import FaultConfig, Outage, Relay

N_FRAMES = 2000
#: wall cap on waiting for a subprocess's event (start-up, an answer, its exit)
SLOW_WALL_S = 120.0
LOOPBACK = "127.0.0.1"


def heartbeat(index: int) -> bytes:
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    return mav.heartbeat_encode(2, 12, 0x81, index, 4).pack(mav)


class Peer(asyncio.DatagramProtocol):
    """A UDP MAVLink endpoint: records every datagram with its arrival time and parses it with pymavlink."""

    def __init__(self) -> None:
        self.loop = asyncio.get_running_loop()
        self.transport: asyncio.DatagramTransport | None = None
        self.parser = mavlink2.MAVLink(None)
        self.parser.robust_parsing = True
        self.datagrams: list[tuple[float, bytes]] = []
        self.messages: list[tuple[float, object]] = []  # valid messages only
        self.bad: list[object] = []

    def connection_made(self, transport) -> None:  # type: ignore[no-untyped-def]
        self.transport = transport

    def datagram_received(self, data: bytes, addr) -> None:  # type: ignore[no-untyped-def]
        t = self.loop.time()
        self.datagrams.append((t, data))
        for msg in self.parser.parse_buffer(data) or []:
            if msg.get_type() == "BAD_DATA":
                self.bad.append(msg)
            else:
                self.messages.append((t, msg))

    @property
    def port(self) -> int:
        assert self.transport is not None
        return self.transport.get_extra_info("sockname")[1]

    def indices(self) -> list[int]:
        return [m.custom_mode for _, m in self.messages]

    def close(self) -> None:
        assert self.transport is not None
        self.transport.close()


async def open_peer() -> Peer:
    loop = asyncio.get_running_loop()
    _, peer = await loop.create_datagram_endpoint(Peer, local_addr=(LOOPBACK, 0))
    return peer


async def send_paced(peer: Peer, addr: tuple[str, int], frames: list[bytes], per_ms: int = 4) -> list[float]:
    """Send ``per_ms`` frames then yield for about a millisecond; return each frame's send time."""
    assert peer.transport is not None
    times = []
    for i, frame in enumerate(frames):
        times.append(peer.loop.time())
        peer.transport.sendto(frame, addr)
        if i % per_ms == per_ms - 1:
            await asyncio.sleep(0.001)
    return times


async def settle(relay: Relay, receiver: Peer, timeout_s: float = 60.0) -> None:
    """Wait until the relay has nothing queued or held and the receiver got everything it sent."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while loop.time() < deadline:
        s = relay.stats.a_to_b
        if s.held == 0 and s.sent + s.undeliverable == s.delivered and len(receiver.datagrams) >= s.sent:
            await asyncio.sleep(0.02)
            return
        await asyncio.sleep(0.01)
    raise AssertionError(f"relay did not settle: {relay.stats}")


def within(measured: float, expected: float, n: int, var: float) -> bool:
    return abs(measured - expected) <= 4 * math.sqrt(var / n)


async def through_relay(faults: FaultConfig, n: int = N_FRAMES):
    """Send n HEARTBEATs sender -> relay(a udpin, b udpout) -> receiver; return (relay stats, receiver, times)."""
    receiver = await open_peer()
    sender = await open_peer()
    try:
        async with Relay(f"udpin:{LOOPBACK}:0", f"udpout:{LOOPBACK}:{receiver.port}", faults) as relay:
            sent_at = await send_paced(sender, relay.local_address("a"), [heartbeat(i) for i in range(n)])
            await settle(relay, receiver)
            stats = relay.stats
            t0_s = relay.started_at_s
    finally:
        sender.close()
        receiver.close()
    # nothing was lost by the kernel: what the relay handed to the socket is what arrived
    assert stats.a_to_b.sent == len(receiver.datagrams)
    assert stats.a_to_b.received == n
    return stats.a_to_b, receiver, sent_at, t0_s


async def test_loss_and_duplication_match_what_was_asked():
    s, receiver, _, _ = await through_relay(FaultConfig(loss_p=0.2, dup_p=0.1, seed=1))
    indices = receiver.indices()
    distinct = set(indices)
    assert len(indices) == s.sent  # every datagram one valid frame
    assert within(1 - len(distinct) / N_FRAMES, 0.2, N_FRAMES, 0.2 * 0.8)
    duplicates = len(indices) - len(distinct)
    assert within(duplicates / len(distinct), 0.1, len(distinct), 0.1 * 0.9)
    assert max(indices.count(i) for i in distinct) == 2
    # the counters say what happened
    assert N_FRAMES - len(distinct) == s.dropped_loss
    assert duplicates == s.duplicated
    assert s.delivered + s.dropped == s.received + s.duplicated


def core_delays_ms(faults: FaultConfig, n: int, dt_s: float = 0.00025) -> list[float]:
    """Frame i's delay as the relay's pure core schedules it, on a fake clock (frames ``dt_s`` apart).

    The shell's only job is to hand each frame to the socket when its time comes, so this is what the
    loopback tests hold the shell to; the core's schedule itself is checked against the asked distribution
    (hand-computed quantiles) in the tests below. Each frame draws the same random numbers whatever its
    receive time, so frame i's delay does not depend on the pacing.
    """
    core = RelayCore(faults)
    sent_at: dict[bytes, float] = {}
    delays: dict[int, float] = {}
    for i in range(n):
        frame = heartbeat(i)
        sent_at[frame] = i * dt_s
        core.push("a_to_b", Chunk(frame, True), i * dt_s)
    for d in core.pop_due(math.inf):
        index = int.from_bytes(d.data[10:14], "little")  # HEARTBEAT's custom_mode: the first payload field
        delays[index] = 1e3 * (d.deliver_at_s - sent_at[d.data])
    assert sorted(delays) == list(range(n))
    return [delays[i] for i in range(n)]


def test_the_core_schedules_delay_and_jitter_as_asked() -> None:
    """On the core's own clock (no host scheduling): uniform on [40, 60) ms, so p10 = 42, p50 = 50 and a
    quarter above 55 (sampling error of the quantiles about 0.3 ms at 4 sigma with 2000 frames)."""
    delays_ms = core_delays_ms(FaultConfig(delay_ms=40, jitter_ms=20, seed=2), N_FRAMES)
    assert min(delays_ms) >= 40 - 1e-9 and max(delays_ms) < 60
    percentiles = statistics.quantiles(delays_ms, n=100)
    assert abs(percentiles[9] - 42) <= 0.6
    assert abs(percentiles[49] - 50) <= 0.6
    assert within(sum(d > 55 for d in delays_ms) / N_FRAMES, 0.25, N_FRAMES, 0.25 * 0.75)


def test_the_core_schedules_a_constant_delay_for_every_frame() -> None:
    delays_ms = core_delays_ms(FaultConfig(delay_ms=25, seed=3), 500)
    assert delays_ms == pytest.approx([25.0] * 500, abs=1e-9)


def assert_never_early_and_not_held(delays_ms: list[float], asked_ms: list[float]) -> None:
    """Over loopback, frame by frame: never before the core's schedule (0.5 ms: the loop's clock
    resolution), and not held back: the median lateness under 40 ms. A busy machine only adds lateness
    (6 ms at p10 with a load of 13-20 on 2 cores, which failed the old +6 ms bar); a shell that ignored the
    schedule (sent at once) fails the first bar, one that applied the delay twice, or armed its timer
    relative to the wrong origin, or only sent when the next datagram came in, fails the second or never
    settles."""
    lateness_ms = [m - a for m, a in zip(delays_ms, asked_ms, strict=True)]
    assert min(lateness_ms) >= -0.5
    assert statistics.median(lateness_ms) <= 40.0


async def test_delay_and_jitter_match_what_was_asked():
    faults = FaultConfig(delay_ms=40, jitter_ms=20, seed=2)
    _, receiver, sent_at, _ = await through_relay(faults)
    delays_ms = {m.custom_mode: 1e3 * (t - sent_at[m.custom_mode]) for t, m in receiver.messages}
    assert len(receiver.messages) == N_FRAMES and sorted(delays_ms) == list(range(N_FRAMES))
    assert_never_early_and_not_held([delays_ms[i] for i in range(N_FRAMES)], core_delays_ms(faults, N_FRAMES))


async def test_constant_delay_is_applied_to_every_frame():
    faults = FaultConfig(delay_ms=25, seed=3)
    _, receiver, sent_at, _ = await through_relay(faults, n=500)
    delays_ms = [1e3 * (t - sent_at[m.custom_mode]) for t, m in receiver.messages]
    assert len(delays_ms) == 500
    # no jitter: frames keep their order
    assert receiver.indices() == list(range(500))
    assert_never_early_and_not_held(delays_ms, core_delays_ms(faults, 500))


async def test_reordering_happens_and_is_counted():
    s, receiver, _, _ = await through_relay(FaultConfig(reorder_p=0.1, seed=4))
    indices = receiver.indices()
    assert sorted(indices) == list(range(N_FRAMES))  # nothing lost or invented
    highest, late = -1, 0
    for i in indices:
        if i < highest:
            late += 1
        highest = max(highest, i)
    assert late == s.reordered
    # a frame is held with probability p when nothing else is held
    assert within(s.reordered / N_FRAMES, 0.1 / 1.1, N_FRAMES, 0.1)


async def test_an_outage_drops_everything_in_its_window():
    """Each frame is sent, then the relay is watched until it has read it: the relay's clock before the send
    and after the read bracket the time the relay took it in. A frame whose bracket lies inside the window
    must be dropped, one whose bracket lies outside must arrive, whatever the load (which only widens the
    brackets). (A paced sender on the wall clock with a 0.15 s window flipped under load: a starved loop sent
    too few frames in it, or read them only after it.)"""
    start_s, end_s = 0.3, 1.3  # relay clock: seconds since it started
    receiver = await open_peer()
    sender = await open_peer()
    brackets: list[tuple[float, float]] = []
    try:
        faults = FaultConfig(outages=(Outage(start_s, end_s - start_s),), seed=5)
        async with Relay(f"udpin:{LOOPBACK}:0", f"udpout:{LOOPBACK}:{receiver.port}", faults) as relay:
            assert sender.transport is not None
            loop = asyncio.get_running_loop()
            deadline = loop.time() + SLOW_WALL_S
            while relay.now_s < end_s + 0.2:
                i = len(brackets)
                lo_s = relay.now_s
                sender.transport.sendto(heartbeat(i), relay.local_address("a"))
                while relay.stats.a_to_b.received <= i:
                    assert loop.time() < deadline, "the relay never read a frame"
                    await asyncio.sleep(0)
                brackets.append((lo_s, relay.now_s))
                await asyncio.sleep(0.001)
            await settle(relay, receiver)
            s = relay.stats.a_to_b
    finally:
        sender.close()
        receiver.close()
    arrived = set(receiver.indices())
    inside = {i for i, (lo, hi) in enumerate(brackets) if lo >= start_s and hi < end_s}
    before = {i for i, (lo, hi) in enumerate(brackets) if hi < start_s}
    after = {i for i, (lo, hi) in enumerate(brackets) if lo >= end_s}
    assert inside and before and after, (len(inside), len(before), len(after))  # ~1000, ~300, ~200 unloaded
    assert not inside & arrived, sorted(inside & arrived)[:10]  # nothing crossed a dead link
    assert before | after <= arrived, sorted((before | after) - arrived)[:10]  # the link is up outside it
    assert s.received == len(brackets) and s.dropped_loss == 0
    assert s.dropped_outage == len(brackets) - len(arrived)


async def test_corrupted_frames_fail_the_receivers_crc_and_are_never_delivered_as_valid():
    s, receiver, _, _ = await through_relay(FaultConfig(corrupt_p=0.3, seed=6))
    assert within(s.corrupted / N_FRAMES, 0.3, N_FRAMES, 0.3 * 0.7)
    assert len(receiver.bad) == s.corrupted
    assert all("invalid MAVLink CRC" in m.reason for m in receiver.bad)
    # every frame that parsed is exactly what was sent, and together they are the rest
    for _, msg in receiver.messages:
        assert bytes(msg.get_msgbuf()) == heartbeat(msg.custom_mode)
    assert len(receiver.messages) == N_FRAMES - s.corrupted
    assert len(set(receiver.indices())) == N_FRAMES - s.corrupted


async def test_both_directions_and_udpin_learns_its_peer():
    vehicle = await open_peer()
    client = await open_peer()
    try:
        async with Relay(f"udpin:{LOOPBACK}:0", f"udpout:{LOOPBACK}:{vehicle.port}") as relay:
            assert client.transport is not None and vehicle.transport is not None
            # the vehicle speaks first: side a has no peer yet, so the frame cannot be delivered
            vehicle.transport.sendto(heartbeat(0), relay.local_address("b"))
            await asyncio.sleep(0.05)
            assert relay.stats.b_to_a.undeliverable == 1
            client.transport.sendto(heartbeat(1), relay.local_address("a"))
            for _ in range(100):
                if vehicle.messages:
                    break
                await asyncio.sleep(0.01)
            # the vehicle answers the address the relay's udpout socket sent from
            vehicle.transport.sendto(heartbeat(2), relay.local_address("b"))
            for _ in range(100):
                if client.messages:
                    break
                await asyncio.sleep(0.01)
            stats = relay.stats
    finally:
        vehicle.close()
        client.close()
    assert vehicle.indices() == [1]
    assert client.indices() == [2]
    assert stats.a_to_b.sent == 1 and stats.b_to_a.sent == 1


@pytest.mark.parametrize("listener_side", ["relay", "autopilot"])
async def test_tcp_stream_is_reframed_into_whole_frames(listener_side):
    """A TCP autopilot (as ArduPilot SITL on 5760) behind the relay; bytes arrive in arbitrary pieces."""
    loop = asyncio.get_running_loop()
    connected: asyncio.Future[tuple[asyncio.StreamReader, asyncio.StreamWriter]] = loop.create_future()

    def on_client(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        if not connected.done():
            connected.set_result((reader, writer))

    client = await open_peer()
    server = None
    if listener_side == "autopilot":
        server = await asyncio.start_server(on_client, LOOPBACK, 0)
        b = f"tcp:{LOOPBACK}:{server.sockets[0].getsockname()[1]}"
    else:
        b = f"tcpin:{LOOPBACK}:0"
    frames = [heartbeat(i) for i in range(200)]
    try:
        async with Relay(f"udpin:{LOOPBACK}:0", b, tcp_retry_s=0.05) as relay:
            if listener_side == "relay":
                reader, writer = await asyncio.open_connection(LOOPBACK, relay.local_address("b")[1])
            else:
                reader, writer = await asyncio.wait_for(connected, SLOW_WALL_S)
            assert client.transport is not None
            client.transport.sendto(frames[0], relay.local_address("a"))  # so that side a learns its peer
            got = await asyncio.wait_for(reader.readexactly(len(frames[0])), SLOW_WALL_S)
            assert got == frames[0]
            stream = b"".join(frames)
            cuts = [0, 1, 2, 3, 7, 20, 21, 22, 50, 333, 1000, 2500, len(stream)]
            for lo, hi in itertools.pairwise(cuts):
                writer.write(stream[lo:hi])
                await writer.drain()
                await asyncio.sleep(0.002)
            for _ in range(200):
                if len(client.datagrams) >= len(frames):
                    break
                await asyncio.sleep(0.01)
            writer.close()
            stats = relay.stats
    finally:
        client.close()
        if server is not None:
            server.close()
            await server.wait_closed()
    # each frame crossed as one whole datagram, in order, whatever the TCP segmentation was
    assert [d for _, d in client.datagrams] == frames
    assert stats.b_to_a.junk == 0


def test_public_names_are_pinned():
    import sitl_bridge.relay as relay_module

    assert sorted(relay_module.__all__) == [
        "DEFAULT_TCP_RETRY_S",
        "Endpoint",
        "FaultConfig",
        "LaneStats",
        "Outage",
        "Relay",
        "RelayStats",
        "format_stats",
        "parse_endpoint",
    ]
    for name in relay_module.__all__:
        assert hasattr(relay_module, name)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("udpin:127.0.0.1:14550", ("udpin", "127.0.0.1", 14550)),
        ("udp:0.0.0.0:0", ("udpin", "0.0.0.0", 0)),
        ("udpout:localhost:14540", ("udpout", "localhost", 14540)),
        ("tcp:127.0.0.1:5760", ("tcp", "127.0.0.1", 5760)),
        ("tcpin:127.0.0.1:0", ("tcpin", "127.0.0.1", 0)),
    ],
)
def test_endpoint_spellings(text, expected):
    from sitl_bridge.relay import Endpoint, parse_endpoint

    assert parse_endpoint(text) == Endpoint(*expected)


@pytest.mark.parametrize(
    "text", ["udpin:127.0.0.1", "serial:/dev/ttyS0:57600", "udpout:h:0", "tcp:h:x", "udpout::1"]
)  # an empty host only for listeners
def test_bad_endpoints_raise_config_error_naming_the_field(text):
    from companion.errors import ConfigError
    from sitl_bridge.relay import parse_endpoint

    with pytest.raises(ConfigError) as err:
        parse_endpoint(text, "--b")
    assert err.value.field == "--b"


async def test_our_simulator_through_a_lossy_laggy_relay():
    """`sitl-bridge sim` (a real subprocess) behind the relay; a raw MAVLink client commands it through faults."""
    import sys

    client = await open_peer()
    faults = FaultConfig(loss_p=0.2, delay_ms=20, jitter_ms=10, dup_p=0.05, corrupt_p=0.05, seed=8)
    async with Relay(f"udpin:{LOOPBACK}:0", f"udpin:{LOOPBACK}:0", faults) as relay:
        sim = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "sitl_bridge", "sim", "--flavor", "px4", "--vehicle", "copter",
            "--endpoint", f"udpout:{LOOPBACK}:{relay.local_address('a')[1]}", "--speedup", "5",
            stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE,
        )  # fmt: skip
        try:
            assert sim.stdout is not None and client.transport is not None
            # generous wall caps on events (a starved machine makes a subprocess slow, never wrong): starting
            # the simulator (imports) took more than 20 s under load
            ready = await asyncio.wait_for(sim.stdout.readline(), SLOW_WALL_S)
            assert ready.startswith(b"sitl-bridge: ready"), ready
            mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
            # MAV_CMD_REQUEST_MESSAGE(AUTOPILOT_VERSION), repeated until answered, as real clients do
            request = mav.command_long_encode(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0).pack(mav)

            def answered() -> bool:
                kinds = {m.get_type() for _, m in client.messages}
                return {"HEARTBEAT", "COMMAND_ACK", "AUTOPILOT_VERSION"} <= kinds

            deadline = asyncio.get_running_loop().time() + SLOW_WALL_S
            while not answered() and asyncio.get_running_loop().time() < deadline:
                client.transport.sendto(request, relay.local_address("b"))
                await asyncio.sleep(0.1)
        finally:
            sim.terminate()
            await asyncio.wait_for(sim.communicate(), SLOW_WALL_S)
        await settle(relay, client, SLOW_WALL_S)  # the frames in flight land (delay + jitter is at most 30 ms)
        stats = relay.stats
    client.close()
    assert sim.returncode == 0
    assert answered()
    heartbeats = [m for _, m in client.messages if m.get_type() == "HEARTBEAT"]
    assert all(m.get_srcSystem() == 1 and m.autopilot == 12 for m in heartbeats)
    acks = [m for _, m in client.messages if m.get_type() == "COMMAND_ACK"]
    assert any(m.command == 512 and m.result == 0 for m in acks)
    # the faults were really applied on the way, both ways, and the receiver's CRC caught the corrupted copies
    assert stats.a_to_b.dropped_loss > 0 and stats.b_to_a.received > 0
    assert stats.a_to_b.sent == len(client.datagrams)
    assert len(client.bad) == stats.a_to_b.corrupted
