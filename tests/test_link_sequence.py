"""Issue 10 row 1: every frame we send must carry the next sequence number, and our simulator counts loss the way
PX4 does, so that a companion (or GCS client) stuck at sequence 0 fails here as it failed on real PX4.

Expected figures are PX4's (``MavlinkReceiver::update_rx_stats``): a component stuck at sequence 0 adds
``0 + 255 - 1 = 254`` lost per frame after its first; real PX4 showed 977 received and 247,904 lost, and
976 * 254 = 247,904.
"""

from __future__ import annotations

import asyncio

from pymavlink.dialects.v20 import common as mavlink

from companion.service._codec import MavlinkCodec
from companion.service._events import SendHeartbeat, SendStatusText
from companion.service.client import GcsClient
from sitl_bridge.protocol import MavlinkCodec as SimCodec
from sitl_bridge.protocol import RxStats


def _seqs(frames: list[bytes]) -> list[int]:
    parser = mavlink.MAVLink(None)
    out: list[int] = []
    for f in frames:
        out += [m.get_seq() for m in parser.parse_buffer(f) or []]
    return out


def test_service_codec_advances_and_wraps_the_sequence() -> None:
    codec = MavlinkCodec(system_id=1, component_id=191)
    frames = [codec.encode(SendHeartbeat(3) if i % 2 else SendStatusText(6, "x")) for i in range(300)]
    assert _seqs(frames) == [i % 256 for i in range(300)]


def test_simulator_codec_advances_the_sequence() -> None:
    codec = SimCodec(system_id=1, component_id=1)
    msg = mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3)
    assert _seqs([codec.pack(msg) for _ in range(260)]) == [i % 256 for i in range(260)]


def test_gcs_client_advances_the_sequence() -> None:
    gcs = GcsClient()
    sent: list[bytes] = []

    class _Tr:
        def sendto(self, data: bytes, addr: object) -> None:
            sent.append(data)

    gcs._tr = _Tr()  # type: ignore[assignment]
    gcs.peers = [("127.0.0.1", 9)]
    for _ in range(5):
        gcs.send(gcs.mav.heartbeat_encode(6, 8, 0, 0, 4))
    assert _seqs(sent) == [0, 1, 2, 3, 4]


def test_rx_stats_count_like_px4() -> None:
    stuck = RxStats()
    for _ in range(977):
        stuck.update(1, 191, 0)
    assert (stuck.received, stuck.lost) == (977, 247_904)  # the figures real PX4 showed (issue 10 row 1)
    good = RxStats()
    for i in range(600):
        good.update(1, 191, i % 256)
    assert (good.received, good.lost) == (600, 0)
    gap = RxStats()
    for s in (10, 11, 15, 16):  # 12, 13, 14 lost
        gap.update(255, 190, s)
    assert gap.lost == 3
    wrap = RxStats()
    for s in (254, 255, 0, 2):  # 1 lost across the wrap
        wrap.update(255, 190, s)
    assert wrap.lost == 1


async def test_companion_sequence_seen_by_the_simulator_over_loopback() -> None:
    """The real service's HEARTBEAT/TIMESYNC stream and a GCS client, counted by the simulator's link stats."""
    from companion.service import CompanionService, ServiceConfig
    from companion.service._sdnotify import SdNotifier
    from sitl_bridge.autopilot import AutopilotConfig
    from sitl_bridge.clock import ScaledClock
    from sitl_bridge.simulator import Simulator
    from sitl_bridge.vehicle import VehicleConfig, default_limits

    cfg = AutopilotConfig(flavor="px4", vehicle=VehicleConfig(kind="plane", limits=default_limits("plane")))
    async with Simulator(cfg, ["udpin:127.0.0.1:0"], clock=ScaledClock(20.0)) as sim:
        port = sim.bound_ports[0]
        svc = CompanionService(
            ServiceConfig(endpoint=f"udpout:127.0.0.1:{port}", speedup=20.0),
            planner="companion.baselines:plan_dubins",
            notifier=SdNotifier(None),
        )
        gcs = GcsClient()
        await svc.start()
        comp = ("127.0.0.1", svc.transport.local_port)  # type: ignore[attr-defined]
        await gcs.start([("127.0.0.1", port)], heartbeat_period_s=0.02)
        try:
            for _ in range(3):  # ACKs that go to the GCS only must not leave gaps in what the autopilot sees
                assert await gcs.command(191, 193, (0.0,), peers=[comp], timeout_s=2.0) == 0
            deadline = asyncio.get_running_loop().time() + 10.0
            while asyncio.get_running_loop().time() < deadline:
                comps = {k: v for rx in sim.link_stats().values() for k, v in rx.components.items()}
                if (
                    comps.get((1, 191))
                    and comps[(1, 191)].received >= 40
                    and comps.get((255, 190))
                    and comps[(255, 190)].received >= 20
                ):
                    break
                await asyncio.sleep(0.05)
        finally:
            await gcs.close()
            await svc.shutdown("test over")
        comps = {k: v for rx in sim.link_stats().values() for k, v in rx.components.items()}
        assert comps[(1, 191)].received >= 40, comps
        assert comps[(1, 191)].lost == 0, comps  # 254 per frame when the sequence is stuck at 0
        assert comps[(255, 190)].lost == 0, comps
