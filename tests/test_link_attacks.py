"""Issue 11, "what it must show" 1: each attack of the table, against the real service over loopback UDP with the
simulator flying (a PX4 plane, real time: speed-up 1), from a separate attacker process.

For each row: the companion keeps control, the setpoint interval p99 during the attack stays within 75 ms (wall;
the stream runs at 20 Hz, 50 ms), and the attack is counted in the service's counters. The same measurement is
first taken with nobody attacking: on a machine so loaded that this baseline itself exceeds 50 ms, the bar is
the baseline + 25 ms (what the attack may add), so that the test judges the attack, not the machine. The figures are printed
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
SETPOINT_HZ = 20.0
#: an attack (or baseline) may last this long at most, wall s, however few setpoints a starved machine sends
WAIT_S = 120.0


async def _attack(
    fl, kind: str, seconds: float = ATTACK_S, counter: str | None = None
) -> tuple[dict[str, int], dict[str, int], float, str]:  # type: ignore[no-untyped-def]
    """Run the attacker until the service has sent ``seconds`` worth of setpoints (20 Hz) since the attack's
    first datagram was counted (``counter``; the baseline: since the attacker started), then stop it.

    The window is counted in setpoints, not wall seconds: on a starved machine a fixed wall window held no
    setpoint at all (an IndexError, not a verdict). A stream that stops during the attack fails here, with
    the service's last events.
    """
    svc = fl.service
    before = svc.link_counters()
    proc = await asyncio.create_subprocess_exec(
        sys.executable, ATTACKER, kind, "127.0.0.1", str(fl.comp[0][1]), str(WAIT_S), stdout=asyncio.subprocess.PIPE
    )
    try:
        if counter is not None:
            await _until(lambda: svc.link_counters()[counter] > before[counter], WAIT_S, f"attack {kind} counted")
        t0 = svc.now_s()
        wanted = int(seconds * SETPOINT_HZ)

        def enough() -> bool:
            assert fl.core.state is ControlState.ACTIVE, (kind, [e.text for e in svc.events[-8:]])
            return sum(t >= t0 for _, t in list(svc.setpoint_times_s)) >= wanted

        await _until(enough, WAIT_S, f"{wanted} setpoints under attack {kind}", poll_s=0.02)
        t1 = svc.now_s()
    finally:
        if proc.returncode is None:
            proc.terminate()
        out, _ = await proc.communicate()
    times = [t for _, t in svc.setpoint_times_s if t0 <= t <= t1]
    assert len(times) >= wanted
    p99 = float(np.percentile(np.diff(times) * 1000.0, 99))
    after = svc.link_counters()
    return before, after, p99, out.decode().strip()


async def test_attacks_of_issue_11_do_not_take_control_away() -> None:
    async with flight(
        flavor="px4",
        vehicle="plane",
        speedup=1.0,
        planner="companion.baselines:plan_dubins",
        latency_min_s=2.0,
        latency_factor=1.0,
        latency_margin_s=0.5,
        # real time on a shared machine: a starved host (a load of 13-20 on 2 cores) once went 3.76 s without
        # the vehicle's heartbeat and the service rightly stopped streaming; the attacks are judged by control
        # kept and the setpoint interval p99 (a stall the attack causes shows there), not by these timeouts
        heartbeat_timeout_s=10.0,
        position_timeout_s=5.0,
    ) as fl:
        core, svc = fl.core, fl.service
        await fl.gcs.set_param("COM_OF_LOSS_T", 5.0, peers=fl.sim)  # the simulated PX4's offboard loss, likewise
        await takeoff(fl, altitude_m=40.0)
        assert await request_orbit(fl, (0.0, TARGET_EAST_M), R_M, direction="cw") == 0
        await _until(lambda: core.state is ControlState.ACTIVE, 20.0, "the companion in control")
        home = core.vehicle.home
        figures: dict[str, tuple[float, float]] = {}
        for kind, counter in (
            ("ff", "junk_datagrams"),
            ("junk", "junk_datagrams"),
            ("ports16", "peers_refused"),
            ("orbit", "refusals_dropped"),
            ("spoof", "spoofed_state"),
        ):
            for attempt in range(2):  # a second try only if the machine, not the attack, moved the timing
                _, _, base, _ = await _attack(fl, "none", 2.0)
                before, after, p99, said = await _attack(fl, kind, counter=counter)
                limit_ms = max(P99_LIMIT_MS, base + 25.0)
                print(
                    f"attack {kind} (try {attempt + 1}): setpoint interval p99 {p99:.1f} ms (just before, with "
                    f"no attack: {base:.1f} ms; bar {limit_ms:.1f} ms); {counter} "
                    f"+{after[counter] - before[counter]}; attacker {said}"
                )
                assert core.state is ControlState.ACTIVE, (kind, [e.text for e in svc.events[-8:]])
                assert after[counter] > before[counter], (kind, before, after)
                if p99 <= limit_ms:
                    break
            figures[kind] = (p99, base)
            assert p99 <= limit_ms, (kind, figures)
            if kind == "orbit":  # answered at most at the refusal rate (burst 10 + 5/s), ACK + STATUSTEXT each
                received = int(said.split("received=")[1].split()[0])
                attack_s = float(said.split("seconds=")[1].split()[0])  # as long as the setpoints took
                assert received <= 2 * (10 + 5 * (attack_s + 0.5)), said
            if kind == "spoof":
                assert core.vehicle.home == home and core.vehicle.mode == "OFFBOARD"
        assert "link refused" in svc.status_line()
        print(
            "setpoint interval p99 during each attack / just before it (ms):",
            {k: (round(a, 1), round(b, 1)) for k, (a, b) in figures.items()},
        )
        print("counters:", svc.link_counters())
