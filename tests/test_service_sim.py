"""Integration over loopback UDP: the service flies ``sitl-bridge sim`` (a real subprocess) with the real planner.

Both sessions run in **lockstep** (issue 13): the simulator is the time master and the service follows its
clock, with the real default timeouts (position 0.5 s, heartbeat 3 s, PX4's COM_OF_LOSS_T 1 s), so a busy
host slows a session down but cannot bend it. Every wait below is in vehicle time
(``service.clock.sleep_until``); the wall-clock bounds of ``_until`` only catch a hang.

One session per flavour (take-off and joining the first circle are the expensive part): a thesis transfer from
an exit angle ends on the circle (radius error < 10 m after one lap, flown length within 3 % of the plan); then,
on the PX4 plane, a moving target (FOLLOW_TARGET) is followed with replans, a GCS mode change stops the stream
within a heartbeat period, and a link loss stops it for good. The link loss is a 5 s outage of the
fault-injecting relay (``sitl_bridge.relay``, ``--lockstep``: its outage window is in simulation time) between
the service and the simulator: every frame both ways is dropped while the lockstep ticks pass, so the
service's clock runs on and its position goes stale, as a radio dropout would (SIGSTOP of the simulator cannot
do that in lockstep: it stops time for everyone, see ``test_lockstep_flight.py``).
The demo test flies the thesis' default exit angle (-30 deg) as well.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
from collections.abc import AsyncIterator
from typing import Any

import pytest

from companion.planner import Scenario, TargetCircle
from companion.service import ControlState
from companion.service._core import Log
from companion.service.demo import (
    ALTITUDE_M,
    MAV_CMD_DO_SET_MODE,
    R_M,
    SPEED,
    TARGET_EAST_M,
    _until,
    check,
    flight,
    fly_transfer,
    request_at_exit_angle,
    request_orbit,
    takeoff,
    thesis_start,
    wait_on_circle,
)
from sitl_bridge.relay import Relay
from tests.sim_helpers import loiter_round_home

pytestmark = pytest.mark.slow
#: The simulator's pace once the service has left (teardown only: in lockstep the service sets the pace).
PACE = 20.0
#: The relay's outage (vehicle s): ten position timeouts, more than PX4's offboard-loss timeout (COM_OF_LOSS_T
#: 1 s) and the service's heartbeat timeout (3 s).
OUTAGE_S = 5.0
#: How long the target moves (vehicle s): 360 m at 3 m/s, seven times the 50 m that triggers a replan (it was
#: 240 s; the assertions need two replans and the centre half-way along).
MOVING_S = 120.0


async def _calibrate(fl, exit_angle_deg: float) -> asyncio.Task[float]:  # type: ignore[no-untyped-def]
    start = thesis_start(exit_angle_deg, R_M, SPEED)
    target = TargetCircle(north_m=0.0, east_m=TARGET_EAST_M, radius_m=R_M, direction="either")
    return asyncio.create_task(fl.service.calibrate(Scenario(start=start, circle=target, limits=fl.service.cfg.limits)))


async def _sleep(fl: Any, dt_s: float) -> None:
    """``dt_s`` of vehicle time (the simulator steps to it: the follower reports the timer)."""
    await fl.service.clock.sleep_until(fl.service.now_s() + dt_s)


@contextlib.asynccontextmanager
async def _relayed_flight(relays: list[Relay], **kw: Any) -> AsyncIterator[Any]:
    """A lockstep :func:`flight` whose service reaches the simulator through a (fault-free) lockstep relay."""
    async with contextlib.AsyncExitStack() as stack:

        async def via(port: int) -> str:
            relay = Relay("udpin:127.0.0.1:0", f"udpout:127.0.0.1:{port}", lockstep=True)
            await stack.enter_async_context(relay)
            relays.append(relay)
            return f"udpout:127.0.0.1:{relay.local_address('a')[1]}"

        async with flight(lockstep=True, speedup=PACE, via=via, **kw) as fl:
            yield fl


async def test_px4_plane_transfer_moving_target_mode_change_and_link_loss() -> None:
    relays: list[Relay] = []
    async with _relayed_flight(relays, flavor="px4", vehicle="plane") as fl:
        relay, core, svc = relays[0], fl.core, fl.service
        assert svc.clock.lockstep and svc.cfg.position_timeout_s == 0.5 and svc.cfg.heartbeat_timeout_s == 3.0
        calib = await _calibrate(fl, -60.0)
        await takeoff(fl)
        await loiter_round_home(fl)
        await calib
        await request_at_exit_angle(fl, -60.0, (0.0, TARGET_EAST_M))
        m = await fly_transfer(fl)
        assert check(m) is None, m
        assert m["actual_exit_angle_deg"] == pytest.approx(-60.0, abs=5.0)
        assert m["setpoint_interval_ms"]["p50"] == pytest.approx(50.0, rel=0.1)

        # --- a moving target: FOLLOW_TARGET drags the circle's centre east at 3 m/s for MOVING_S (vehicle time)
        plans_before = core.plan_index
        t0 = svc.now_s()
        east = TARGET_EAST_M
        while svc.now_s() - t0 < MOVING_S:
            east = TARGET_EAST_M + 3.0 * (svc.now_s() - t0)
            fl.gcs.follow_target(0.0, east, 0.0, 3.0, timestamp_ms=int(svc.now_s() * 1000), peers=fl.comp)
            await _sleep(fl, 0.2)
            assert core.state is ControlState.ACTIVE, svc.events[-5:]
        # replanned as it moved (every 10 s or 50 m)
        print(f"moving target: {core.plan_index - plans_before} plans in {MOVING_S:g} s, centre {core._planned_centre}")
        assert core.plan_index - plans_before >= 2, [e.text for e in svc.events[-10:]]
        assert core._planned_centre is not None
        # the circle moved with the target (each plan aims at the centre predicted for when it takes effect)
        assert core._planned_centre[1] - TARGET_EAST_M > 0.5 * (east - TARGET_EAST_M)

        # --- a GCS takes the vehicle (AUTO.LOITER): PX4 acks only the GCS (issue 10 row 10), so the companion
        # learns it from the next HEARTBEAT (1 Hz): the stream stops within one heartbeat period (+ 0.2 s)
        t_cmd = svc.now_s()
        result = await fl.gcs.command(1, MAV_CMD_DO_SET_MODE, (129.0, 4.0, 3.0), peers=fl.sim)
        assert result == 0
        await _until(lambda: core.state is ControlState.IDLE, fl.wall(5.0) + 10.0, "idle after the mode change")
        last_sp = max(t for _, t in svc.setpoint_times_s)
        stop_latency_s = last_sp - t_cmd
        print(f"mode change -> last setpoint: {stop_latency_s * 1000:.0f} ms vehicle time")
        assert stop_latency_s < 1.2
        n = len(svc.setpoint_times_s)
        await _sleep(fl, 2.0)
        assert len(svc.setpoint_times_s) == n  # and it stays stopped

        # --- link loss: control again, then the relay drops everything both ways for OUTAGE_S (vehicle time)
        assert await request_orbit(fl, (0.0, TARGET_EAST_M), R_M, direction="cw") == 0
        await _until(
            lambda: core.state is ControlState.ACTIVE, fl.wall(core.latency_s() * 3 + 30) + 10, "control again"
        )
        # when the service logs the link loss, on its own clock: not when this test next looks (during the outage
        # the simulator runs on alone, so how much vehicle time passes before the test looks is the host's load)
        stale_at_s: list[float] = []
        log_entry = svc._log

        def note_stale(entry: Log, now: float | None = None) -> None:
            if "position stale" in entry.text:
                stale_at_s.append(svc.now_s() if now is None else now)
            log_entry(entry, now)

        svc._log = note_stale  # type: ignore[method-assign]
        t_cut = relay.now_s
        relay.add_outage(t_cut, OUTAGE_S)
        losses = core.stats.link_losses
        await _until(lambda: core.state is ControlState.IDLE, fl.wall(OUTAGE_S) + 10.0, "idle after the link loss")
        t_idle = svc.now_s()
        svc._log = log_entry  # type: ignore[method-assign]
        # the position timeout (0.5 s) fired, well inside the outage: not the heartbeat's (3 s)
        assert core.stats.link_losses == losses + 1
        assert "position stale" in " ".join(e.text for e in svc.events[-5:])
        assert len(stale_at_s) == 1 and stale_at_s[0] - t_cut < 0.5 + 0.3, (t_cut, stale_at_s)
        n = len(svc.setpoint_times_s)
        assert relay.stats.a_to_b.dropped_outage > 0 and relay.stats.b_to_a.dropped_outage > 0
        await _until(lambda: relay.now_s > t_cut + OUTAGE_S, fl.wall(OUTAGE_S) + 10.0, "the end of the outage")
        await _until(lambda: core.vehicle.position_age_s(svc.now_s()) < 0.5, fl.wall(5.0) + 10.0, "the link back")
        await _sleep(fl, 3.0)
        assert core.state is ControlState.IDLE and len(svc.setpoint_times_s) == n  # no resume without a request
        assert max(t for _, t in svc.setpoint_times_s) <= t_idle


async def test_ardupilot_copter_transfer_in_guided() -> None:
    """ArduPilot flavour, a copter given the thesis limits (so it flies like the thesis' vehicle): the companion
    first puts it on the initial circle itself (a transfer from straight flight after take-off), then flies the
    thesis geometry's transfer from exit angle 0 deg, all in GUIDED. The target circle is 600 m here, not the
    thesis' 500 m: with the thesis limits 500 m is the minimum turn radius, so an outward error on it cannot be
    corrected, and the simulated copter (unlike the plane) does not hold such a circle within 10 m. A copter at
    20-30 m/s is beyond ArduCopter's own caps (WPNAV_SPEED 10 m/s) and its SITL airframe's top speed, so this
    planner-geometry flight uses the simulator's ideal tracker (``--response ideal``)."""
    from companion.dynamics import DEFAULT_THESIS_LIMITS

    async with flight(
        flavor="ardupilot",
        vehicle="copter",
        speedup=PACE,
        lockstep=True,
        limits=DEFAULT_THESIS_LIMITS,
        sim_response="ideal",
    ) as fl:
        assert fl.tm.flavor == "ardupilot" and fl.service.clock.lockstep
        fl.service.keep_setpoints = bool(os.environ.get("COMPANION_TEST_DUMP"))
        calib = await _calibrate(fl, 0.0)
        await takeoff(fl)
        await calib
        # a copter with a 20 m/s minimum speed must be moving before anything can be planned: the GCS flies it
        # north at 20 m/s (GUIDED velocity targets, 10 Hz of vehicle time) until the companion starts streaming
        gcs, mav = fl.gcs, fl.gcs.mav

        async def north() -> None:
            while fl.core.state in (ControlState.IDLE, ControlState.PLANNING):
                gcs.send(
                    mav.set_position_target_local_ned_encode(
                        0, 1, 1, 1, 0x0DC3, 0, 0, -ALTITUDE_M, SPEED, 0, 0, 0, 0, 0, 0, 0
                    ),
                    fl.sim,
                )
                await _sleep(fl, 0.1)

        streamer = asyncio.create_task(north())
        await _until(lambda: fl.tm.velocity_ned_mps[0] > SPEED - 0.5, fl.wall(60.0) + 5, "20 m/s north")
        await _sleep(fl, 3.0)  # a steady velocity to predict from
        assert await request_orbit(fl, (0.0, 0.0), R_M, direction="ccw") == 0
        try:
            first = await fly_transfer(fl, laps=0.0)
        finally:
            await streamer
        assert first["length_error_pct"] is not None and abs(first["length_error_pct"]) < 3.0, first
        assert fl.tm.mode == "GUIDED"
        await wait_on_circle(fl, (0.0, 0.0), R_M, SPEED, tol_m=2.0, steady_s=10.0)
        await request_at_exit_angle(fl, 0.0, (0.0, TARGET_EAST_M), target_radius_m=600.0)
        m = await fly_transfer(fl, radius_m=600.0)
        print("ardupilot copter:", m)
        if os.environ.get("COMPANION_TEST_DUMP"):
            import numpy as np

            np.savez(
                os.environ["COMPANION_TEST_DUMP"],
                track=np.array(list(fl.service.track)),
                setpoints=np.array(fl.service.setpoint_log),
                t_start=fl.core.vehicle_time_s(fl.core.active_plan_start_s),
                t_arr=fl.core.vehicle_time_s(fl.core.arrival_s),
            )
        assert fl.tm.mode == "GUIDED"
        assert check(m) is None, m
        assert m["actual_exit_angle_deg"] == pytest.approx(0.0, abs=5.0)
