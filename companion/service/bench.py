"""Benchmark: setpoint intervals while the planner is busy (``python -m companion.service.bench``).

Runs the service in real time (speed-up 1) against a minimal stand-in autopilot on loopback UDP (it reports
itself armed and in the air, enters OFFBOARD when asked and flies to each setpoint), takes control with a
transfer, then asks for a new circle every few seconds so that replans keep the planning worker busy while
setpoints stream. Prints p50 / p99 / max of the setpoint intervals as the vehicle received them, over the
windows in which a plan was being computed and over the whole stream, against the nominal 50 ms.
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import json
import math
import sys
import time
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from companion.metrics import percentiles_ms
from companion.modes import px4_custom_mode
from companion.service._config import ServiceConfig
from companion.service._offboard import ControlState
from companion.service._recorder import NoOpRecorder
from companion.service._sdnotify import SdNotifier
from companion.service._shell import CompanionService
from companion.service._worker import DEFAULT_PLANNER
from companion.service.client import GcsClient

__all__ = ["StandInAutopilot", "main"]


class StandInAutopilot(asyncio.DatagramProtocol):
    """Just enough PX4 for the service: HEARTBEAT 1 Hz, LOCAL_POSITION_NED 20 Hz, OFFBOARD on request."""

    def __init__(self) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.mav.robust_parsing = True
        self.peers: set[tuple[str, int]] = set()
        self.mode = px4_custom_mode("AUTO.LOITER")
        self.t0 = time.monotonic()
        self.pos = (500.0, 0.0, -100.0)
        self.vel = (0.0, -20.0, 0.0)
        self.received: list[float] = []  # wall time of each setpoint received
        self.tr: asyncio.DatagramTransport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.tr = transport  # type: ignore[assignment]

    def now(self) -> float:
        return time.monotonic() - self.t0

    def send(self, msg: Any) -> None:
        data = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        for p in self.peers:
            assert self.tr is not None
            self.tr.sendto(data, p)

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:  # type: ignore[override]
        self.peers.add(addr)
        for m in self.mav.parse_buffer(data) or []:
            name = m.get_type()
            if name == "SET_POSITION_TARGET_LOCAL_NED":
                self.received.append(time.monotonic())
                self.pos, self.vel = (m.x, m.y, m.z), (m.vx, m.vy, m.vz)
            elif name == "COMMAND_LONG":
                if m.command == 176:
                    self.mode = (int(m.param2) << 16) | (int(m.param3) << 24)
                elif m.command == 512 and int(m.param1) == 242:
                    self.send(
                        self.mav.home_position_encode(473_977_420, 85_455_940, 488_000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0)
                    )
                self.send(self.mav.command_ack_encode(m.command, 0, 0, 0, m.get_srcSystem(), m.get_srcComponent()))

    async def run(self) -> None:
        k = 0
        while True:
            ms = int(self.now() * 1000)
            if k % 20 == 0:
                self.send(self.mav.heartbeat_encode(1, 12, 1 | 128, self.mode, 4))
                self.send(self.mav.extended_sys_state_encode(0, 2))
                self.send(
                    self.mav.home_position_encode(473_977_420, 85_455_940, 488_000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0)
                )
            if self.mode != px4_custom_mode("OFFBOARD"):  # fly a ccw circle of 500 m by itself
                phi = -20.0 / 500.0 * self.now()
                self.pos = (500.0 * math.cos(phi), 500.0 * math.sin(phi), -100.0)
                self.vel = (20.0 * math.sin(phi), -20.0 * math.cos(phi), 0.0)
            self.send(self.mav.local_position_ned_encode(ms, *self.pos, *self.vel))
            k += 1
            await asyncio.sleep(0.05)


async def bench(*, seconds: float, planner: str, replan_every_s: float) -> dict[str, Any]:
    loop = asyncio.get_running_loop()
    vehicle = StandInAutopilot()
    tr, _ = await loop.create_datagram_endpoint(lambda: vehicle, local_addr=("127.0.0.1", 0))
    port = tr.get_extra_info("sockname")[1]
    cfg = ServiceConfig(endpoint=f"udpout:127.0.0.1:{port}", allowed_gcs_ids=(255,), latency_min_s=3.0)
    service = CompanionService(cfg, planner=planner, recorder=NoOpRecorder(), notifier=SdNotifier(None))
    vtask = asyncio.create_task(vehicle.run())
    gcs = GcsClient()
    busy: list[tuple[float, float]] = []  # wall windows in which a plan was being computed
    try:
        await service.start()
        await gcs.start([("127.0.0.1", service.transport.local_port)])  # type: ignore[attr-defined]
        await asyncio.sleep(2.0)
        centres = [(0.0, 1500.0), (0.0, 1600.0)]
        i = 0
        t_end = time.monotonic() + seconds
        next_req = time.monotonic()
        busy_since: float | None = None
        first = True
        while time.monotonic() < t_end:
            now = time.monotonic()
            ready = first or service.core.state is ControlState.ACTIVE  # replans only once in control
            if now >= next_req and service.core.pending is None and ready:
                first = False
                c = centres[i % 2]
                i += 1
                await gcs.command(191, 34, (500.0, 20.0, 0, -1.0, 0, 0, -100.0), frame=1, x=0, y=round(c[1] * 1e4))
                next_req = now + replan_every_s
            pending = service.core.pending is not None
            if pending and busy_since is None:
                busy_since = now
            elif not pending and busy_since is not None:
                busy.append((busy_since, now))
                busy_since = None
            await asyncio.sleep(0.01)
        if busy_since is not None:
            busy.append((busy_since, time.monotonic()))
    finally:
        state = service.core.state
        stats = service.core.stats
        await service.shutdown("bench finished")
        await gcs.close()
        vtask.cancel()
        tr.close()
    rx = vehicle.received
    intervals = [(b, 1000.0 * (b - a)) for a, b in itertools.pairwise(rx) if b - a < 5.0]
    during = [d for t, d in intervals if any(s <= t <= e for s, e in busy)]
    return {
        "nominal_ms": 1000.0 / cfg.setpoint_hz,
        "while_planning_ms": percentiles_ms(during),
        "all_ms": percentiles_ms([d for _, d in intervals]),
        "plans_ok": stats.plans_ok,
        "plans_failed": stats.plans_failed,
        "solve_wall_s": [round(x, 3) for x in stats.solve_wall_s],
        "planning_windows": len(busy),
        "final_state": state.value,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m companion.service.bench", description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=20.0, help="how long to stream (wall s)")
    p.add_argument("--planner", default=DEFAULT_PLANNER, help="module:function (default the real planner)")
    p.add_argument("--replan-every", type=float, default=3.0, help="seconds between requests")
    p.add_argument("--json", action="store_true", help="print JSON")
    args = p.parse_args(argv)
    r = asyncio.run(bench(seconds=args.seconds, planner=args.planner, replan_every_s=args.replan_every))
    if args.json:
        print(json.dumps(r, indent=2))
    else:
        w, a = r["while_planning_ms"], r["all_ms"]
        print(
            f"setpoint interval while planning: p50 {w['p50']:.1f} ms, p99 {w['p99']:.1f} ms, max {w['max']:.1f} ms "
            f"(n={w['n']}, nominal {r['nominal_ms']:.0f} ms)"
            if w["n"]
            else "no setpoints while planning"
        )
        print(
            f"setpoint interval overall:        p50 {a['p50']:.1f} ms, p99 {a['p99']:.1f} ms, max {a['max']:.1f} ms "
            f"(n={a['n']})"
            if a["n"]
            else "no setpoints at all"
        )
        print(f"plans: {r['plans_ok']} ok, {r['plans_failed']} failed; solve wall s {r['solve_wall_s']}")
    ok = r["while_planning_ms"]["n"] > 0 and r["final_state"] != ControlState.IDLE.value
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
