"""Issue 11, "what it must show" 1: each attack of the table, against the real service over loopback UDP with the
simulator flying (a PX4 plane, real time: speed-up 1), from a separate attacker process.

For each row: the companion keeps control, the setpoint interval p99 during the attack stays within 75 ms (wall;
the stream runs at 20 Hz, 50 ms), and the attack is counted in the service's counters. The figures are printed
(``pytest -s``) and quoted in docs/security.md. Row "claiming system id 255" needs signing: see
tests/test_link_signing.py.
"""

from __future__ import annotations

import asyncio
import sys
from pathlib import Path

import numpy as np
import pytest

from companion.service import ControlState
from companion.service.demo import R_M, TARGET_EAST_M, _until, flight, request_orbit, takeoff

pytestmark = pytest.mark.slow

ATTACKER = str(Path(__file__).with_name("_attacker.py"))
ATTACK_S = 3.0
P99_LIMIT_MS = 75.0


async def _attack(fl, kind: str) -> tuple[dict[str, int], dict[str, int], float, str]:  # type: ignore[no-untyped-def]
    svc = fl.service
    before = svc.link_counters()
    t0 = svc.now_s()
    proc = await asyncio.create_subprocess_exec(
        sys.executable, ATTACKER, kind, "127.0.0.1", str(fl.comp[0][1]), str(ATTACK_S),
        stdout=asyncio.subprocess.PIPE)
    out, _ = await proc.communicate()
    t1 = svc.now_s()
    times = [t for _, t in svc.setpoint_times_s if t0 + 0.3 <= t <= t1 - 0.3]
    p99 = float(np.percentile(np.diff(times) * 1000.0, 99))
    after = svc.link_counters()
    return before, after, p99, out.decode().strip()


async def test_attacks_of_issue_11_do_not_take_control_away() -> None:
    async with flight(flavor="px4", vehicle="plane", speedup=1.0, planner="companion.baselines:plan_dubins",
                      latency_min_s=2.0, latency_factor=1.0, latency_margin_s=0.5) as fl:
        core, svc = fl.core, fl.service
        await takeoff(fl, altitude_m=40.0)
        assert await request_orbit(fl, (0.0, TARGET_EAST_M), R_M, direction="cw") == 0
        await _until(lambda: core.state is ControlState.ACTIVE, 20.0, "the companion in control")
        home = core.vehicle.home
        figures: dict[str, float] = {}
        for kind, counter in (("ff", "junk_datagrams"), ("junk", "junk_datagrams"), ("ports16", "peers_refused"),
                              ("orbit", "refusals_dropped"), ("spoof", "spoofed_state")):
            before, after, p99, said = await _attack(fl, kind)
            figures[kind] = p99
            print(f"attack {kind}: setpoint interval p99 {p99:.1f} ms; {counter} +{after[counter] - before[counter]}"
                  f"; attacker {said}; counters {after}")
            assert core.state is ControlState.ACTIVE, (kind, [e.text for e in svc.events[-8:]])
            assert after[counter] > before[counter], (kind, before, after)
            assert p99 <= P99_LIMIT_MS, (kind, p99)
            if kind == "orbit":  # answered at most at the refusal rate: burst 10 + 5/s
                received = int(said.split("received=")[1].split()[0])
                assert received <= 10 + 5 * (ATTACK_S + 1) + 10, said  # + a few HEARTBEATs
            if kind == "spoof":
                assert core.vehicle.home == home and core.vehicle.mode == "OFFBOARD"
        assert "link refused" in svc.status_line()
        print("setpoint interval p99 during each attack (ms):", {k: round(v, 1) for k, v in figures.items()})
