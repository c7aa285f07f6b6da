"""Issue 3 item 1: MAVSDK-Python 4 (``mavsdk.asyncio``) as an outside client flies the PX4-flavoured simulator.

Two tests: the in-process :class:`~sitl_bridge.Simulator` (so MAVSDK's position, velocity and flight mode can be
compared with the simulator's truth at the same instant), and the ``sitl-bridge sim --flavor px4`` subprocess
flying a 200 m square with ``set_position_velocity_ned``, stopping offboard into hold, and the offboard-loss
fallback once MAVSDK's setpoints stop (watched by a second, raw pymavlink client).

The square is flown by the copter: the thesis plane turns no tighter than 500 m, so a 200 m square is not a path
it can fly (it would cut every corner by hundreds of metres).
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import math
import threading
import time

import mavsdk.logging
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.plugins.offboard import PositionNedYaw, VelocityNedYaw
from mavsdk.plugins.telemetry import FlightMode, LandedState
from pymavlink import mavutil
from sim_helpers import free_udp_port, running_sim

from sitl_bridge.autopilot import AutopilotConfig
from sitl_bridge.clock import ScaledClock
from sitl_bridge.simulator import Simulator
from sitl_bridge.vehicle import VehicleConfig, default_limits

SPEEDUP = 10.0
#: cap on the square flight's waits for events (a mode in telemetry, a leg flown), wall s: a busy machine
#: makes them slow, never wrong (2.4 s a leg and well under 1 s a mode change unloaded)
WAIT_WALL_S = 60.0
LOG: list[str] = []
mavsdk.logging.log_subscribe(lambda level, msg, *rest: (LOG.append(msg), True)[1])

MODE_NAMES = {
    "AUTO.LOITER": FlightMode.HOLD,
    "AUTO.TAKEOFF": FlightMode.TAKEOFF,
    "OFFBOARD": FlightMode.OFFBOARD,
    "AUTO.LAND": FlightMode.LAND,
}


async def _wait_for(predicate, timeout_s: float, what: str, every_s: float = 0.05):
    deadline = time.monotonic() + timeout_s
    while True:
        value = await predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        await asyncio.sleep(every_s)


@contextlib.asynccontextmanager
async def mavsdk_client(port: int):
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(cfg) as sdk:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await sdk.first_autopilot(timeout_s=10)
        yield system


async def _healthy(tel: TelemetryAsync):
    async def ok():
        h = await tel.health()
        return h.is_armable and h.is_global_position_ok and h.is_local_position_ok and h.is_home_position_ok

    await _wait_for(ok, 10.0, "healthy")


async def _take_off(tel, act, par, alt_m: float):
    await par.set_param_float("COM_OF_LOSS_T", 5.0)  # sim seconds: 0.5 s of wall time at speedup 10
    await act.set_takeoff_altitude(alt_m)
    await act.arm()

    async def armed():
        return await tel.armed()

    await _wait_for(armed, 5.0, "armed")
    await act.takeoff()

    async def up():
        return (await tel.position()).relative_altitude_m > alt_m - 1.0 and (await tel.flight_mode()) == FlightMode.HOLD

    await _wait_for(up, 20.0, "take-off to hold")


async def test_mavsdk_telemetry_matches_the_simulator_truth():
    port = free_udp_port()
    vcfg = VehicleConfig(kind="copter", limits=default_limits("copter"))
    sim = Simulator(
        AutopilotConfig(flavor="px4", vehicle=vcfg), [f"udpout:127.0.0.1:{port}"], clock=ScaledClock(SPEEDUP)
    )
    async with sim, mavsdk_client(port) as system:
        tel, act, off, par = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system), ParamAsync(system)
        await _healthy(tel)
        assert (await tel.flight_mode()) == MODE_NAMES[sim.mode]
        await _take_off(tel, act, par, 15.0)
        await off.set_position_velocity_ned(PositionNedYaw(0.0, 0.0, -15.0, 0.0), VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
        await asyncio.sleep(0.3)
        await off.start()

        async def offboard():
            return (await tel.flight_mode()) == FlightMode.OFFBOARD

        await _wait_for(offboard, 3.0, "OFFBOARD in telemetry")
        assert sim.mode == "OFFBOARD"
        await off.set_position_velocity_ned(
            PositionNedYaw(300.0, 100.0, -25.0, 0.0), VelocityNedYaw(6.0, 2.0, -0.5, 0.0)
        )
        # Truth history: every state the simulator reported from (streams go out at the end of each advance).
        # On a loaded machine MAVSDK's cache can be a few hundred ms old, so each reading must equal one of the
        # truth states of the last 3 s, to the codec's rounding, rather than "now".
        history: list[tuple[float, object]] = []
        advance = sim.autopilot.advance

        def recording_advance(now_s: float) -> None:
            advance(now_s)
            history.append((time.monotonic(), sim.autopilot.state))

        sim.autopilot.advance = recording_advance  # type: ignore[method-assign]
        moving = 0
        try:
            for _ in range(10):
                await asyncio.sleep(0.2)
                pv = await tel.position_velocity_ned()
                vel = await tel.velocity_ned()  # from GLOBAL_POSITION_INT vx/vy/vz
                gpos = await tel.position()
                now = time.monotonic()
                p = (pv.position.north_m, pv.position.east_m, pv.position.down_m)
                recent = [st for t, st in history if now - t < 3.0]
                best = min(recent, key=lambda st: math.dist(p, st.position_ned_m))
                assert math.dist(p, best.position_ned_m) < 0.01  # float32 on the wire
                v = (pv.velocity.north_m_s, pv.velocity.east_m_s, pv.velocity.down_m_s)
                assert math.dist(v, best.velocity_ned_mps) < 0.01
                assert (
                    min(math.dist((vel.north_m_s, vel.east_m_s, vel.down_m_s), st.velocity_ned_mps) for st in recent)
                    < 0.02
                )  # cm/s on the wire
                assert min(abs(gpos.relative_altitude_m - st.altitude_m) for st in recent) < 0.002  # mm
                moving += math.hypot(*best.velocity_ned_mps) > 2.0
        finally:
            sim.autopilot.advance = advance  # type: ignore[method-assign]
        assert moving >= 5  # most readings were taken while it flew
        # at rest the match is exact, with no allowance for lag at all
        await off.set_position_velocity_ned(
            PositionNedYaw(*sim.state.position_ned_m[:2], -25.0, 0.0), VelocityNedYaw(0.0, 0.0, 0.0, 0.0)
        )

        async def still():
            return math.hypot(*sim.state.velocity_ned_mps) < 0.01

        await _wait_for(still, 10.0, "standing still")
        await asyncio.sleep(0.3)
        pv = await tel.position_velocity_ned()
        p = (pv.position.north_m, pv.position.east_m, pv.position.down_m)
        assert math.dist(p, sim.state.position_ned_m) < 0.05
        await off.stop()

        async def held():
            return (await tel.flight_mode()) == FlightMode.HOLD

        await _wait_for(held, 3.0, "HOLD")
        assert sim.mode == "AUTO.LOITER"


async def test_mavsdk_usual_flow_set_setpoint_then_start_at_once_enters_offboard():
    """Issue 10 rows 13 and 7: ``set_position_velocity_ned(...)`` then ``offboard.start()`` with no pause.

    Real PX4 accepts it (OFFBOARD about 0.8 s later: the next HEARTBEAT), since commander needs only one fresh
    setpoint (offboardCheck.cpp); our simulator used to answer COMMAND_DENIED. On the way up, the climb-out after
    NAV_TAKEOFF is reported as landed state TAKEOFF (PX4's EXTENDED_SYS_STATE stream), not ON_GROUND.
    """
    port = free_udp_port()
    vcfg = VehicleConfig(kind="copter", limits=default_limits("copter"))
    sim = Simulator(
        AutopilotConfig(flavor="px4", vehicle=vcfg), [f"udpout:127.0.0.1:{port}"], clock=ScaledClock(SPEEDUP)
    )
    async with sim, mavsdk_client(port) as system:
        tel, act, off = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)
        await _healthy(tel)
        assert (await tel.landed_state()) == LandedState.ON_GROUND
        await act.set_takeoff_altitude(25.0)  # a climb of about 8 s (0.8 s of wall time) to watch
        await act.arm()
        await act.takeoff()
        climbing: list[float] = []

        async def climbing_out():
            # (MAVSDK's cached flight mode still says HOLD from before the take-off: watch the altitude)
            if (await tel.landed_state()) == LandedState.TAKING_OFF and sim.state.altitude_m > 2.0:
                climbing.append(sim.state.altitude_m)
            return (await tel.position()).relative_altitude_m > 24.0 and (await tel.flight_mode()) == FlightMode.HOLD

        await _wait_for(climbing_out, 20.0, "take-off to hold", every_s=0.02)
        assert climbing, "no TAKEOFF landed state during the climb"
        await _wait_for(lambda: _is(tel.landed_state(), LandedState.IN_AIR), 5.0, "IN_AIR after the take-off")
        # the usual MAVSDK flow: no pause between the first setpoint and start()
        await off.set_position_velocity_ned(PositionNedYaw(5.0, 0.0, -25.0, 0.0), VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
        await off.start()  # raises OffboardError(COMMAND_DENIED) if refused
        await _wait_for(lambda: _is(tel.flight_mode(), FlightMode.OFFBOARD), 3.0, "OFFBOARD in telemetry")
        assert sim.mode == "OFFBOARD"


async def _is(awaitable, value) -> bool:
    return (await awaitable) == value


def _square_legs(side_m: float):
    corners = [(0.0, 0.0), (side_m, 0.0), (side_m, side_m), (0.0, side_m), (0.0, 0.0)]
    return list(itertools.pairwise(corners))


def _distance_to_square(north_m: float, east_m: float, side_m: float) -> float:
    """Distance from a point to the square's perimeter (a telemetry sample may lag into the previous leg)."""
    best = math.inf
    for (n0, e0), (n1, e1) in _square_legs(side_m):
        dn, de = (n1 - n0) / side_m, (e1 - e0) / side_m
        along = max(0.0, min(side_m, (north_m - n0) * dn + (east_m - e0) * de))
        best = min(best, math.hypot(north_m - (n0 + dn * along), east_m - (e0 + de * along)))
    return best


def _trapezoid(t_s: float, length_m: float, speed_mps: float, accel_mps2: float) -> tuple[float, float]:
    """Distance and speed along a leg flown from rest to rest: accelerate, cruise, brake (a smooth setpoint)."""
    t_a = speed_mps / accel_mps2
    d_a = 0.5 * accel_mps2 * t_a * t_a
    t_c = (length_m - 2 * d_a) / speed_mps
    if t_s <= t_a:
        return 0.5 * accel_mps2 * t_s * t_s, accel_mps2 * t_s
    if t_s <= t_a + t_c:
        return d_a + speed_mps * (t_s - t_a), speed_mps
    t_b = min(t_s - t_a - t_c, t_a)
    return d_a + speed_mps * t_c + speed_mps * t_b - 0.5 * accel_mps2 * t_b * t_b, speed_mps - accel_mps2 * t_b


async def test_mavsdk_flies_a_200m_square_offboard_then_holds_and_falls_back_on_setpoint_loss():
    speed, side, alt = 10.0, 200.0, 20.0
    with running_sim(flavor="px4", vehicle="copter", speedup=SPEEDUP, client_listens=True) as sim:
        monitor = mavutil.mavlink_connection(sim.udpout_url, source_system=254, source_component=190)
        monitor.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        seen: list[tuple[float, object]] = []
        stop_monitor = threading.Event()

        def watch():
            while not stop_monitor.is_set():
                msg = monitor.recv_match(type=["HEARTBEAT", "STATUSTEXT"], blocking=True, timeout=0.2)
                if msg is not None:
                    seen.append((time.monotonic(), msg))

        watcher = threading.Thread(target=watch, daemon=True)
        watcher.start()
        track_errors: list[float] = []
        async with mavsdk_client(sim.client_port) as system:
            tel, act, off, par = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system), ParamAsync(system)
            await _healthy(tel)
            await _take_off(tel, act, par, alt)
            start = await tel.position_velocity_ned()
            assert math.hypot(start.position.north_m, start.position.east_m) < 1.0
            await off.set_position_velocity_ned(PositionNedYaw(0.0, 0.0, -alt, 0.0), VelocityNedYaw(0, 0, 0, 0))
            await asyncio.sleep(0.3)
            await off.start()

            async def offboard():
                return (await tel.flight_mode()) == FlightMode.OFFBOARD

            await _wait_for(offboard, WAIT_WALL_S, "OFFBOARD")

            for (n0, e0), (n1, e1) in _square_legs(side):
                dn, de = (n1 - n0) / side, (e1 - e0) / side
                t0 = time.monotonic()
                while True:
                    s_m, v = _trapezoid((time.monotonic() - t0) * SPEEDUP, side, speed, 2.5)
                    await off.set_position_velocity_ned(
                        PositionNedYaw(n0 + dn * s_m, e0 + de * s_m, -alt, 0.0),
                        VelocityNedYaw(dn * v, de * v, 0.0, 0.0),
                    )
                    pv = await tel.position_velocity_ned()
                    pn, pe = pv.position.north_m, pv.position.east_m
                    track_errors.append(_distance_to_square(pn, pe, side))
                    if s_m >= side - 1e-6 and math.hypot(pn - n1, pe - e1) < 1.0:
                        break
                    assert time.monotonic() - t0 < WAIT_WALL_S, "leg took too long"
                    await asyncio.sleep(0.05)
            assert max(track_errors) < 5.0
            assert len(track_errors) > 40

            # the last setpoint is the corner at rest: wait until the vehicle is there and has stopped. The
            # legs are paced by the wall clock (MAVSDK cannot follow lockstep), so on a busy machine the
            # simulator falls behind the setpoints and reaches the corner still moving; a hold entered then
            # is a hold of where it was at the switch, overshot and flown back to (1.75 m between the two
            # samples below at a load of 13-20), which is not what the hold check is about
            async def at_rest_on_the_corner():
                pv = await tel.position_velocity_ned()
                v = pv.velocity
                return (
                    math.hypot(pv.position.north_m, pv.position.east_m) < 1.0
                    and math.hypot(v.north_m_s, v.east_m_s, v.down_m_s) < 0.2
                )

            await _wait_for(at_rest_on_the_corner, WAIT_WALL_S, "the vehicle at rest on the last corner")
            # stop offboard into hold: it stays where it is (where it was told, the corner, and not moving)
            await off.stop()

            async def held():
                return (await tel.flight_mode()) == FlightMode.HOLD

            await _wait_for(held, WAIT_WALL_S, "HOLD after stop()")
            here = await tel.position_velocity_ned()
            assert math.hypot(here.position.north_m, here.position.east_m) < 1.5
            await asyncio.sleep(0.5)
            there = await tel.position_velocity_ned()
            assert (
                math.dist(
                    (here.position.north_m, here.position.east_m), (there.position.north_m, there.position.east_m)
                )
                < 1.0
            )
            # back into offboard, then MAVSDK goes away: its setpoints stop
            await off.set_position_velocity_ned(PositionNedYaw(0.0, 0.0, -alt, 0.0), VelocityNedYaw(0, 0, 0, 0))
            await asyncio.sleep(0.3)
            await off.start()
            await _wait_for(offboard, WAIT_WALL_S, "OFFBOARD again")
        # the MAVSDK instance is destroyed, its setpoints stop: the simulator falls back to AUTO.LOITER, says so
        t_gone = time.monotonic()
        hold = 4 << 16 | 3 << 24

        def after(kind):
            return [m for t, m in list(seen) if t > t_gone and m.get_type() == kind and m.get_srcComponent() == 1]

        for _ in range(100):  # up to 5 s
            if any(m.custom_mode == hold for m in after("HEARTBEAT")):
                break
            await asyncio.sleep(0.05)
        await asyncio.sleep(0.3)
        stop_monitor.set()
        watcher.join()
        monitor.close()
        before = [m for t, m in seen if t <= t_gone and m.get_type() == "HEARTBEAT"]
        assert before and before[-1].custom_mode == 6 << 16  # it was in OFFBOARD when MAVSDK went away
        modes = [m.custom_mode for m in after("HEARTBEAT")]
        assert hold in modes, modes
        texts = [m.text for m in after("STATUSTEXT")]
        assert any("offboard" in t.lower() for t in texts), texts
        assert sim.proc.poll() is None
