"""Issue 10 row 3: STATUSTEXT longer than 50 characters in MAVLink 2 chunks, reassembled as PX4 does.

Expected values are PX4's (MavlinkStatustextHandler.cpp): chunks of one id appended in chunk_seq order, done at
the first chunk shorter than 50 characters, 126 characters at most, "[ missing ... ]" for a gap, a single-chunk
message (id 0) shows 49 characters.
"""

from __future__ import annotations

import asyncio

from pymavlink.dialects.v20 import common as mavlink

from companion._statustext import Reassembler, chunks
from companion.service._codec import MavlinkCodec
from companion.service._events import SendStatusText

LONG = "companion: planner refused: ScenarioError: start: speed 0 m/s is outside the limits"  # 84 characters


def _frames(data: bytes) -> list:  # type: ignore[type-arg]
    return mavlink.MAVLink(None).parse_buffer(data) or []


def test_chunks_follow_pxs_rules() -> None:
    assert chunks("x" * 49) == ["x" * 49]
    assert chunks(LONG) == [LONG[:50], LONG[50:]]
    assert chunks("y" * 100) == ["y" * 50, "y" * 50, ""]  # the last chunk must hold the NUL
    cut = "".join(chunks("z" * 300))
    assert len(cut) == 126 and cut.endswith("...")


def test_the_service_codec_sends_one_id_with_chunk_seq_and_px4_reassembles_it() -> None:
    codec = MavlinkCodec(system_id=1, component_id=191)
    msgs = _frames(codec.encode(SendStatusText(4, LONG)))
    assert [(m.id, m.chunk_seq) for m in msgs] == [(1, 0), (1, 1)]
    assert [m.get_seq() for m in msgs] == [0, 1]
    asm = Reassembler()
    got = [t for m in msgs for _, t in asm.feed(m.severity, m.text, m.id, m.chunk_seq)]
    assert got == [LONG]
    again = _frames(codec.encode(SendStatusText(4, LONG)))
    assert {m.id for m in again} == {2}  # a new id per message
    short = _frames(codec.encode(SendStatusText(6, "companion: plan 1: 811 m")))
    assert [(m.id, m.chunk_seq, m.text) for m in short] == [(0, 0, "companion: plan 1: 811 m")]


def test_reassembly_marks_a_lost_chunk_as_px4_does() -> None:
    asm = Reassembler()
    assert asm.feed(4, "a" * 50, 7, 0) == []
    assert asm.feed(4, "c" * 10, 7, 2) == [(4, "a" * 50 + "[ missing ... ]" + "c" * 10)]
    asm.feed(4, "b" * 50, 8, 0)  # its last chunk lost; the next message publishes it
    assert asm.feed(6, "next", 0, 0) == [(4, "b" * 50 + "[ missing ... ]"), (6, "next")]
    assert asm.feed(6, "s" * 50, 0, 0) == [(6, "s" * 49)]  # a single chunk shows 49 characters on PX4


async def test_a_long_refusal_reaches_the_simulator_and_a_gcs_whole() -> None:
    from companion.service import CompanionService, ServiceConfig
    from companion.service._sdnotify import SdNotifier
    from companion.service.client import GcsClient
    from sitl_bridge.autopilot import AutopilotConfig
    from sitl_bridge.clock import ScaledClock
    from sitl_bridge.simulator import Simulator
    from sitl_bridge.vehicle import VehicleConfig, default_limits

    cfg = AutopilotConfig(flavor="px4", vehicle=VehicleConfig(kind="plane", limits=default_limits("plane")))
    async with Simulator(cfg, ["udpin:127.0.0.1:0"], clock=ScaledClock(1.0)) as sim:
        port = sim.bound_ports[0]
        svc = CompanionService(ServiceConfig(endpoint=f"udpout:127.0.0.1:{port}"), notifier=SdNotifier(None))
        await svc.start()
        gcs = GcsClient()
        await gcs.start([("127.0.0.1", svc.transport.local_port)], heartbeat_period_s=0.1)  # type: ignore[attr-defined]
        try:
            loop = asyncio.get_running_loop()
            deadline = loop.time() + 10.0
            while svc.peer_table.pinned is None or len(svc.peer_table.broadcast_addresses()) < 2:
                assert loop.time() < deadline, "no autopilot and GCS on the link"
                await asyncio.sleep(0.05)
            text = LONG[len("companion: ") :]
            svc._apply(svc.core._say(4, "warn", "plan", text), svc.now_s())
            for _ in range(100):  # a second at most
                if any(t == LONG for *_, t in sim.autopilot.codec.statustexts_in) and any(
                    t == LONG for *_, t in gcs.tm.statustexts
                ):
                    break
                await asyncio.sleep(0.01)
        finally:
            await gcs.close()
            await svc.shutdown("test over")
        assert (1, 191, 4, LONG) in sim.autopilot.codec.statustexts_in
        assert (1, 191, LONG) in gcs.tm.statustexts
