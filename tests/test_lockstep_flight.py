"""A thesis transfer flown in lockstep (the simulator a real subprocess, the service in-process) with the real
default timeouts (position 0.5 s, heartbeat 3 s, PX4's COM_OF_LOSS_T 1 s), and stalls of either side that
would end the flight on a wall clock: a 1.5 s freeze of the service's event loop and a 1.5 s SIGSTOP of the
simulator, each three times the position timeout. In lockstep both simply stop time for everyone.

Expected values: the transfer's pass mark is the demo's (radius error < 10 m after one lap, flown length within
3 %); a 50 ms timer in lockstep fires every 50 ms of simulation time exactly (the protocol's definition).
"""

from __future__ import annotations

import asyncio
import os
import signal
import time

import pytest

from companion.planner._types import Scenario, TargetCircle
from companion.service import ControlState
from companion.service.demo import (
    R_M,
    SPEED,
    TARGET_EAST_M,
    _until,
    check,
    flight,
    fly_transfer,
    request_at_exit_angle,
    takeoff,
    thesis_start,
)
from tests.sim_helpers import loiter_round_home

pytestmark = pytest.mark.slow


async def test_lockstep_transfer_survives_stalls_of_either_side_with_the_real_timeouts() -> None:
    async with flight(flavor="px4", vehicle="plane", speedup=20.0, lockstep=True) as fl:
        svc, core = fl.service, fl.core
        assert svc.clock.lockstep and svc.cfg.position_timeout_s == 0.5 and svc.cfg.heartbeat_timeout_s == 3.0
        start = thesis_start(-30.0, R_M, SPEED)
        target = TargetCircle(north_m=0.0, east_m=TARGET_EAST_M, radius_m=R_M, direction="either")
        calib = asyncio.create_task(svc.calibrate(Scenario(start=start, circle=target, limits=svc.cfg.limits)))
        await takeoff(fl)
        await loiter_round_home(fl)
        await calib
        await request_at_exit_angle(fl, -30.0, (0.0, TARGET_EAST_M))
        transfer = asyncio.create_task(fly_transfer(fl))
        await _until(lambda: core.state is ControlState.ACTIVE, 120.0, "control")

        # the service's host freezes for 1.5 s of wall time (three position timeouts)
        t0 = svc.now_s()
        time.sleep(1.5)  # noqa: ASYNC251 - the point: the event loop stalls
        await asyncio.sleep(0.2)
        assert core.state is ControlState.ACTIVE, svc.events[-5:]
        # the simulator's host freezes for 1.5 s of wall time
        os.kill(fl.proc.pid, signal.SIGSTOP)
        try:
            await asyncio.sleep(1.5)
        finally:
            os.kill(fl.proc.pid, signal.SIGCONT)
        assert core.state is ControlState.ACTIVE, svc.events[-5:]
        assert core.stats.link_losses == 0
        assert svc.now_s() - t0 < 60.0  # (time did not run on while either side was frozen: at most a few ticks)

        m = await transfer
        assert check(m) is None, m
        assert m["actual_exit_angle_deg"] == pytest.approx(-30.0, abs=5.0)
        iv = m["setpoint_interval_ms"]
        assert iv["max"] == pytest.approx(50.0, abs=1e-6) and iv["p50"] == pytest.approx(50.0, abs=1e-6), iv
        assert not [e for e in svc.events if e.level == "error"], [e.text for e in svc.events if e.level == "error"]
