"""Lockstep: the simulator as time master, the companion's clock following it (issue 13).

Pure: the wire format (HIL_SENSOR ticks, HIL_ACTUATOR_CONTROLS acks) and the master's bookkeeping. Then the
real pieces over loopback UDP in one process: a :class:`Simulator` with a :class:`LockstepClock` and a
:class:`LockstepFollower` with a timer. Expected values are the protocol's definition (a 50 ms timer fires at
exactly every 50 ms of simulation time; time stands still while a follower has not acknowledged), not numbers
read back from the code.
"""

from __future__ import annotations

import asyncio
import itertools
import math
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.service._clock import LockstepFollower, MonotonicClock
from companion.service._transport import make_transport
from sitl_bridge._lockstep import (
    ACK_MSG_ID,
    FLAG_LEAVING,
    FLAG_LOCKSTEP,
    TICK_MSG_ID,
    LockstepClock,
    LockstepState,
    decode_lockstep,
    encode_ack,
    encode_tick,
    lockstep_msgid,
)
from sitl_bridge.autopilot import AutopilotConfig
from sitl_bridge.simulator import Simulator
from sitl_bridge.vehicle import VehicleConfig, default_limits

MAV = mavlink.MAVLink(None, srcSystem=1, srcComponent=191)


# ---------------------------------------------------------------- wire format


def test_tick_and_ack_are_the_px4_lockstep_messages() -> None:
    tick = encode_tick(MAV, 1_234_567)
    assert lockstep_msgid(tick) == TICK_MSG_ID == 107  # HIL_SENSOR
    assert decode_lockstep(tick).time_usec == 1_234_567
    ack = encode_ack(MAV, 5_000_000, next_in_s=0.05, hold_in_s=None)
    assert lockstep_msgid(ack) == ACK_MSG_ID == 93  # HIL_ACTUATOR_CONTROLS
    m = decode_lockstep(ack)
    assert m.time_usec == 5_000_000 and m.flags == FLAG_LOCKSTEP
    assert m.controls[0] == pytest.approx(0.05, abs=1e-9) and math.isnan(m.controls[1])
    bye = decode_lockstep(encode_ack(MAV, 0, next_in_s=math.inf, hold_in_s=3.0, leaving=True))
    assert bye.flags == FLAG_LOCKSTEP | FLAG_LEAVING
    assert bye.controls[0] == 10.0 and bye.controls[1] == 3.0  # clamped to 10 s ahead


def test_other_frames_and_junk_are_not_lockstep() -> None:
    hb = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(MAV)
    assert lockstep_msgid(hb) is None
    tick = encode_tick(MAV, 10)
    assert lockstep_msgid(tick + b"\x00") is None  # not one whole frame
    assert lockstep_msgid(tick[:-1]) is None
    assert lockstep_msgid(b"") is None and lockstep_msgid(b"\xfd" * 40) is None
    bad = bytearray(tick)
    bad[12] ^= 0x55  # a payload byte: the CRC no longer matches
    assert lockstep_msgid(bytes(bad)) == TICK_MSG_ID and decode_lockstep(bytes(bad)) is None


# ---------------------------------------------------------------- the master's bookkeeping


def test_master_waits_for_every_follower_and_never_passes_a_next_timer_or_hold() -> None:
    st = LockstepState()
    assert st.limit_us(1_000_000) == 1_000_000  # nobody to wait for
    assert st.on_ack((1, 191), "a", 0, 0, 0.05, math.nan, FLAG_LOCKSTEP)  # hello
    assert st.ever_followed and not st.lagging(0)
    assert st.limit_us(1_000_000) == 50_000  # not past its next timer
    assert st.lagging(50_000)  # after a tick of 50 ms it lags until it acks 50 ms
    assert st.on_ack((1, 191), "a", 50_000, 50_000, 0.05, 0.02, FLAG_LOCKSTEP)
    assert not st.lagging(50_000)
    assert st.limit_us(1_000_000) == 70_000  # its hold (a solve in progress) comes first
    assert not st.on_ack((1, 191), "a", 50_000, 10_000, 0.05, math.nan, FLAG_LOCKSTEP)  # an old ack: ignored
    assert not st.on_ack((1, 191), "a", 50_000, 90_000, 0.05, math.nan, FLAG_LOCKSTEP)  # from the future: ignored
    assert not st.on_ack((2, 1), "b", 50_000, 50_000, 0.05, math.nan, 0)  # no lockstep flag: not a follower
    st.on_ack((1, 191), "a", 50_000, 50_000, 0, math.nan, FLAG_LOCKSTEP | FLAG_LEAVING)
    assert not st.followers and st.limit_us(1_000_000) == 1_000_000


# ---------------------------------------------------------------- over loopback


async def _until_time(f: LockstepFollower, t_s: float, wall_s: float = 20.0) -> None:
    for _ in range(int(wall_s / 0.01)):
        if f.now_s() >= t_s:
            return
        await asyncio.sleep(0.01)
    raise AssertionError(f"simulation time stuck at {f.now_s()} s, short of {t_s} s")


def _sim(clock: LockstepClock) -> Simulator:
    cfg = AutopilotConfig(flavor="px4", vehicle=VehicleConfig(kind="plane", limits=default_limits("plane")))
    return Simulator(cfg, ["udpin:127.0.0.1:0"], clock=clock)


async def test_a_follower_timer_fires_on_exact_simulation_time_and_time_waits_for_it() -> None:
    master = LockstepClock(10.0)
    async with _sim(master) as sim:
        f = LockstepFollower()
        got: list[bytes] = []
        tr = f.wrap(make_transport(f"udpout:127.0.0.1:{sim.bound_ports[0]}"))
        fired: list[float] = []
        stall = {"wall_s": 0.0}

        async def timer() -> None:
            t = 0.0
            while True:
                t += 0.05
                await f.sleep_until(t)
                fired.append(f.now_s())
                if stall["wall_s"]:
                    time.sleep(stall["wall_s"])  # noqa: ASYNC251 - a host too busy to run the follower: nobody moves
                    stall["wall_s"] = 0.0

        await tr.start(got.append)
        task = asyncio.create_task(timer())
        try:
            for _ in range(400):
                await asyncio.sleep(0.01)
                if f.now_s() > 2.0:
                    break
            assert f.now_s() > 2.0, "lockstep did not advance"
            assert got, "the simulator's frames reach the follower"
            assert all(abs(t - round(t / 0.05) * 0.05) < 1e-6 for t in fired)  # on the tick, to the microsecond
            assert [round(b - a, 6) for a, b in itertools.pairwise(fired)] == [0.05] * (len(fired) - 1)
            # a stall of 0.5 s wall: the simulation does not run ahead of the follower
            stall["wall_s"] = 0.5
            t_before = f.now_s()
            await asyncio.sleep(0.6)
            assert master.now_s() - f.now_s() <= 0.05 + 1e-9
            assert f.now_s() - t_before < 50.0  # without lockstep, 10x for 0.6 s
        finally:
            task.cancel()
            await tr.close()


async def test_time_stands_still_until_the_first_follower_and_is_paced_after_the_last_leaves() -> None:
    master = LockstepClock(20.0)
    async with _sim(master) as sim:
        await asyncio.sleep(0.3)
        assert master.now_s() == 0.0  # as PX4's simulator waits for PX4
        f = LockstepFollower()
        tr = f.wrap(make_transport(f"udpout:127.0.0.1:{sim.bound_ports[0]}"))
        await tr.start(lambda data: None)
        f.poke()  # a follower with no timer says hello by hand
        for _ in range(300):
            await asyncio.sleep(0.01)
            if master.now_s() > 1.0:
                break
        assert master.now_s() > 1.0
        await f.close()
        await tr.close()
        t0, w0 = master.now_s(), time.monotonic()
        await asyncio.sleep(0.5)
        rate = (master.now_s() - t0) / (time.monotonic() - w0)
        assert 2.0 < rate < 21.0  # paced at 20x once everyone has left (generous: a busy host runs slow)


async def test_a_solve_takes_its_wall_time_in_vehicle_time() -> None:
    """While a plan is being computed the vehicle's time runs no faster than wall time, and the plan lands at
    submission + measured solve time: the planning latency is the solve time, not the solve time x speed-up."""
    master = LockstepClock(10.0)
    async with _sim(master) as sim:
        f = LockstepFollower()
        tr = f.wrap(make_transport(f"udpout:127.0.0.1:{sim.bound_ports[0]}"))
        await tr.start(lambda data: None)

        async def timer() -> None:
            t = 0.0
            while True:
                t += 0.05
                await f.sleep_until(t)

        task = asyncio.create_task(timer())
        try:
            await _until_time(f, 1.0)
            solve = f.solve_started()
            t0, w0 = f.now_s(), time.monotonic()
            await asyncio.sleep(0.4)  # the worker computes for 0.4 s of wall time
            ran_s = f.now_s() - t0
            assert ran_s <= time.monotonic() - w0 + 0.02
            await f.solve_finished(solve, 0.4)
            # lands at submission + solve time (or a hair later: the hold grew with the wall clock, which also
            # counts the event loop's own delays)
            assert t0 + 0.4 - 1e-6 <= f.now_s() <= t0 + 0.4 + 0.05
            await _until_time(f, t0 + 2.0)  # and free again afterwards
        finally:
            task.cancel()
            await tr.close()


async def test_the_monotonic_clock_is_unchanged_wall_time() -> None:
    c = MonotonicClock(2.0)
    t0 = c.now_s()
    await c.sleep_until(t0 + 0.2)
    assert 0.19 <= c.now_s() - t0 < 1.0
    assert c.solve_started() is None and not c.lockstep
