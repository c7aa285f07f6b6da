"""The demo flight (see ``companion demo``): simulator subprocess + in-process service + scripted GCS.

Everything the companion does here it does over MAVLink on loopback UDP: the GCS's orbit request goes to
component 191 as a COMMAND_INT DO_ORBIT, the setpoints go to the simulator as SET_POSITION_TARGET_LOCAL_NED.
Times: the service and the simulator both run ``speedup`` times faster than wall time; every number in the
summary is in the vehicle's time.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import json
import logging
import math
import os
import re
import signal
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from companion.dynamics import DEFAULT_THESIS_LIMITS, VehicleLimits
from companion.errors import CompanionError
from companion.metrics import flight_summary
from companion.planner import Scenario, StartState, TargetCircle
from companion.service._config import ServiceConfig
from companion.service._offboard import ControlState
from companion.service._recorder import open_recorder
from companion.service._sdnotify import SdNotifier
from companion.service._shell import CompanionService
from companion.service._worker import DEFAULT_PLANNER
from companion.service.client import GcsClient, phase_rad

__all__ = [
    "Flight",
    "check",
    "flight",
    "fly",
    "fly_transfer",
    "request_at_exit_angle",
    "request_orbit",
    "start_sim",
    "summarise",
    "takeoff",
    "thesis_start",
    "wait_on_circle",
]

_READY = re.compile(r"^sitl-bridge: ready .*local_ports=(\S+)")
MAV_FRAME_LOCAL_NED = 1
MAV_CMD_DO_ORBIT = 34
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_REQUEST_MESSAGE = 512
MAV_CMD_DO_SET_MODE = 176
COMPANION = 191
SPEED = 20.0  # m/s: the thesis' start speed (v_min) and the orbit speed asked for
R_M = 500.0
TARGET_EAST_M = 1500.0
ALTITUDE_M = 100.0


log = logging.getLogger("companion.demo")


class DemoFailed(CompanionError):
    pass


def thesis_start(exit_angle_deg: float, radius_m: float, speed_mps: float) -> StartState:
    """The thesis' start state at exit angle theta on the initial circle (ccw about (0, 0)), in local NED."""
    th = math.radians(exit_angle_deg)
    # thesis x = east, y = north: position r (cos th, sin th), velocity v (-sin th, cos th)
    return StartState(
        north_m=radius_m * math.sin(th),
        east_m=radius_m * math.cos(th),
        v_north_mps=speed_mps * math.cos(th),
        v_east_mps=-speed_mps * math.sin(th),
    )


async def start_sim(
    *,
    flavor: str,
    vehicle: str,
    speedup: float,
    limits: VehicleLimits,
    tmpdir: str,
    response: str = "autopilot",
    lockstep: bool = False,
) -> tuple[asyncio.subprocess.Process, int]:
    """``sitl-bridge sim`` with one udpin endpoint on a free port; returns the process and the port.

    ``response``: ``"autopilot"`` (the flavour's own position control) or ``"ideal"`` (a perfect tracker).
    ``lockstep``: the simulator is the time master (``--lockstep``).
    """
    lim_path = Path(tmpdir) / "limits.json"
    lim_path.write_text(json.dumps(limits.to_dict()))
    proc = await asyncio.create_subprocess_exec(
        sys.executable,
        "-m",
        "sitl_bridge",
        "sim",
        "--flavor",
        flavor,
        "--vehicle",
        vehicle,
        "--speedup",
        repr(float(speedup)),
        "--limits",
        str(lim_path),
        "--endpoint",
        "udpin:127.0.0.1:0",
        "--response",
        response,
        *(["--lockstep"] if lockstep else []),
        stdin=asyncio.subprocess.DEVNULL,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )
    assert proc.stdout is not None
    try:
        while True:
            line = (await asyncio.wait_for(proc.stdout.readline(), 20.0)).decode()
            if not line:
                err = (await proc.stderr.read()).decode()[-500:] if proc.stderr else ""
                raise DemoFailed(f"simulator exited before it was ready: {err.strip()}")
            m = _READY.match(line)
            if m:
                return proc, int(m.group(1).split(",")[0])
    except TimeoutError:
        proc.kill()
        await proc.wait()
        raise DemoFailed("simulator did not get ready within 20 s") from None


async def _stop_sim(proc: asyncio.subprocess.Process) -> None:
    if proc.returncode is None:
        with contextlib.suppress(ProcessLookupError):
            proc.send_signal(signal.SIGTERM)
        try:
            await asyncio.wait_for(proc.wait(), 5.0)
        except TimeoutError:
            proc.kill()
            await proc.wait()


async def _until(pred: Any, timeout_wall_s: float, what: str, poll_s: float = 0.005) -> None:
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_wall_s
    while not pred():
        if loop.time() > deadline:
            raise DemoFailed(f"timed out waiting for {what}")
        await asyncio.sleep(poll_s)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


#: In lockstep the vehicle's time runs as fast as the machine allows; wall-clock bounds on waits assume at least
#: this rate (vehicle seconds per wall second), far below what an idle or a loaded machine gives.
LOCKSTEP_WALL_RATE = 0.5
#: The simulator's pace once the service has left a lockstep flight (teardown only).
LOCKSTEP_PACE = 20.0


def stale_timeout_s(speedup: float) -> float:
    """Staleness timeouts for a simulation run ``speedup`` times faster than real time, s of vehicle time.

    A scheduling hiccup of the host (a busy shared machine) of h seconds of wall time is h * speedup seconds of
    vehicle time, so the service's position timeout and the simulated PX4's offboard-loss timeout
    (COM_OF_LOSS_T) are raised to half a wall second (never below the real defaults of 0.5 s / 1 s); the
    heartbeat timeout to twice that. At speed-up 1 the defaults stand.
    """
    return max(1.0, 0.5 * speedup) if speedup > 1.0 else 1.0


def divergence_limit_m(speedup: float) -> float:
    """The divergence failsafe's cross-track limit for a simulation run ``speedup`` times faster, m.

    A host hiccup of h wall seconds starves the simulated autopilot of setpoints for h * speedup vehicle
    seconds; on the shared 2-core machine (setpoint intervals p99 ~0.5 s of vehicle time at speed-up 10) the
    simulated plane then drifts off the 500 m circle by tens of metres and comes back. The limit grows with
    the speed-up beyond 5 (100 m at 10); at speed-up 1 it is the configured default (50 m).
    """
    from companion.service._config import DEFAULT_CROSS_TRACK_MAX_M

    return DEFAULT_CROSS_TRACK_MAX_M * max(1.0, speedup / 5.0)


class Flight:
    """A running simulator, the companion service on its link, and a scripted ground station (255/190)."""

    def __init__(
        self, proc: asyncio.subprocess.Process, port: int, service: CompanionService, gcs: GcsClient, speedup: float
    ) -> None:
        self.proc, self.port, self.service, self.gcs, self.k = proc, port, service, gcs, speedup
        self.progress: asyncio.Task[None] | None = None  # the progress printer (``--progress``), if any
        self.sim = [("127.0.0.1", port)]
        self.comp = [("127.0.0.1", service.transport.local_port)]  # type: ignore[attr-defined]

    @property
    def tm(self) -> Any:
        return self.gcs.tm

    @property
    def core(self) -> Any:
        return self.service.core

    def wall(self, vehicle_s: float) -> float:
        return vehicle_s / self.k


def progress_line(fl: Flight) -> str:
    """One line of progress: the companion's state, the autopilot's mode, vehicle time, height, and the distance
    to the circle the companion was asked for (local NED)."""
    core, tm = fl.core, fl.tm
    t_s = core.vehicle_time_s(fl.service.now_s())
    p = tm.position_ned_m
    where = "no position yet" if p is None else f"{-p[2]:.0f} m up"
    req = core.request
    if p is not None and req is not None:
        cn, ce = req.centre_ne_m
        where += f", {abs(math.hypot(p[0] - cn, p[1] - ce) - req.radius_m):.0f} m from the asked circle"
    return f"companion demo: t {t_s:7.1f} s  {tm.mode or '?':<12} companion {core.state.name.lower():<8} {where}"


async def report_progress(fl: Flight, out: Any, period_wall_s: float = 2.0) -> None:
    """Print :func:`progress_line` every ``period_wall_s`` until cancelled (the demo's long silent minute)."""
    while True:
        await asyncio.sleep(period_wall_s)
        with contextlib.suppress(Exception):  # a progress line must never break the flight
            print(progress_line(fl), file=out, flush=True)


@contextlib.asynccontextmanager
async def flight(
    *,
    flavor: str,
    vehicle: str,
    speedup: float,
    limits: VehicleLimits = DEFAULT_THESIS_LIMITS,
    planner: str | None = None,
    recorder: Any = None,
    sim_response: str = "autopilot",
    service_limits: VehicleLimits | None = None,
    lockstep: bool = False,
    via: Any = None,
    **cfg: Any,
) -> Any:
    """Start the simulator and the service, yield a :class:`Flight`, and stop everything (hold first).

    ``limits`` are the simulated airframe's and, unless ``service_limits`` is given, the service's too.

    ``lockstep=True``: the simulator is the time master and the service follows its time
    (:mod:`companion.service._clock`); the flight runs as fast as the two can go, and the real default timeouts
    apply (a busy machine slows it down instead of bending it). ``speedup`` is then only the simulator's pace
    after the service has left. ``via``: an async callable given the simulator's port that returns the service's
    endpoint (a relay in front of the simulator: the soak); by default the service talks to it directly."""
    with tempfile.TemporaryDirectory(prefix="companion-demo-") as tmp:
        proc, port = await start_sim(
            flavor=flavor,
            vehicle=vehicle,
            speedup=speedup,
            limits=limits,
            tmpdir=tmp,
            response=sim_response,
            lockstep=lockstep,
        )
        clock = None
        if lockstep:
            from companion.service._clock import LockstepFollower

            clock = LockstepFollower(system_id=1, component_id=COMPANION)
            speedup = 1.0  # service seconds are vehicle seconds; budgets in real seconds
        stale_s = stale_timeout_s(speedup)
        endpoint = await via(port) if via is not None else f"udpout:127.0.0.1:{port}"
        base: dict[str, Any] = dict(
            endpoint=endpoint,
            speedup=speedup,
            limits=service_limits or limits,
            allowed_gcs_ids=(255,),
            default_speed_mps=SPEED,
            altitude_min_m=5.0,
            latency_min_s=3.0,
            latency_factor=1.5,
            latency_margin_s=1.0,
            position_timeout_s=max(0.5, stale_s),
            heartbeat_timeout_s=max(3.0, 2 * stale_s),
            # the mode command is resent every 0.5 s until the HEARTBEAT shows it: give
            # it the same wall margin (3 s of vehicle time is 0.25 s wall at speed-up 12)
            mode_switch_timeout_s=max(3.0, 2 * stale_s),
            cross_track_max_m=divergence_limit_m(speedup),
        )
        if lockstep:  # the real defaults: a busy host cannot make anything stale in lockstep
            from companion.service._config import DEFAULT_HEARTBEAT_TIMEOUT_S, DEFAULT_POSITION_TIMEOUT_S

            base.update(position_timeout_s=DEFAULT_POSITION_TIMEOUT_S, heartbeat_timeout_s=DEFAULT_HEARTBEAT_TIMEOUT_S)
        base.update(cfg)
        service = CompanionService(
            ServiceConfig(**base),
            planner=planner or DEFAULT_PLANNER,
            recorder=recorder if recorder is not None else open_recorder(None),
            notifier=SdNotifier(None),
            clock=clock,
        )
        gcs = GcsClient(vehicle=vehicle)
        fl: Flight | None = None
        try:
            await service.start()
            fl = Flight(proc, port, service, gcs, LOCKSTEP_WALL_RATE if lockstep else speedup)
            await gcs.start(fl.sim + fl.comp, heartbeat_period_s=max(1.0 / speedup, 0.05))
            # (lockstep: the simulator's time starts when the service's first ack is in, after its start-up)
            await _until(
                lambda: gcs.tm.flavor is not None and gcs.tm.position_ned_m is not None,
                60.0 if lockstep else 15.0,
                "the vehicle's heartbeat",
            )
            if gcs.tm.flavor == "px4" and stale_s > 1.0:
                await gcs.set_param("COM_OF_LOSS_T", stale_s, peers=fl.sim)
            yield fl
        finally:
            if fl is not None and fl.progress is not None:
                fl.progress.cancel()
            await service.shutdown("flight finished")
            await gcs.close()
            await _stop_sim(proc)


async def takeoff(fl: Flight, altitude_m: float = ALTITUDE_M) -> None:
    """Arm and climb to ``altitude_m`` above home (PX4: NAV_TAKEOFF, AMSL; ArduCopter: GUIDED + NAV_TAKEOFF)."""
    tm, gcs = fl.tm, fl.gcs
    await gcs.command_ok(1, MAV_CMD_REQUEST_MESSAGE, (242,), peers=fl.sim)
    await _until(lambda: tm.home_alt_m is not None, 5.0, "HOME_POSITION")
    log.info("vehicle up (%s, mode %s): arming and taking off", tm.flavor, tm.mode)
    if tm.flavor == "ardupilot" and getattr(fl.gcs, "vehicle", "copter") == "plane":
        await plane_takeoff_ardupilot(fl, altitude_m)
        return
    if tm.flavor == "ardupilot":
        await gcs.command_ok(1, MAV_CMD_DO_SET_MODE, (1.0, 4.0), peers=fl.sim)  # GUIDED
        await gcs.command_ok(1, MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), peers=fl.sim)
        alt_param = altitude_m
    else:
        await gcs.command_ok(1, MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), peers=fl.sim)
        alt_param = tm.home_alt_m + altitude_m
    await gcs.command_ok(1, MAV_CMD_NAV_TAKEOFF, (0, 0, 0, math.nan, math.nan, math.nan, alt_param), peers=fl.sim)
    await _until(
        lambda: tm.landed_state == 2 and -tm.position_ned_m[2] > altitude_m - 5.0, fl.wall(300.0) + 10.0, "the take-off"
    )
    log.info("airborne at %.0f m", -tm.position_ned_m[2])


MAV_CMD_DO_REPOSITION = 192
ARDUPLANE_TAKEOFF = 13


def plane_airframe(vehicle: str, limits: VehicleLimits = DEFAULT_THESIS_LIMITS) -> VehicleLimits | None:
    """The simulated plane's own limits: the thesis' 500 m turn radius is the planner's (the mission's), and an
    airframe that could turn no tighter than the plans it is given could never correct an outward error; the
    simulated airframe turns to 80 % of it (still far wider than its bank limit allows), as a real one would."""
    if vehicle != "plane":
        return None
    return dataclasses.replace(limits, r_min_m=0.8 * limits.r_min_m)


async def plane_takeoff_ardupilot(fl: Flight, altitude_m: float) -> None:
    """ArduPlane: take-off is a mode (TAKEOFF climbs to TKOFF_ALT, then LOITER); NAV_TAKEOFF is for quadplanes."""
    tm, gcs = fl.tm, fl.gcs
    await gcs.set_param("TKOFF_ALT", altitude_m, peers=fl.sim)
    await gcs.command_ok(1, MAV_CMD_DO_SET_MODE, (1.0, float(ARDUPLANE_TAKEOFF)), peers=fl.sim)
    await gcs.command_ok(1, MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), peers=fl.sim)
    await _until(lambda: -tm.position_ned_m[2] > altitude_m - 5.0, fl.wall(300.0) + 10.0, "the take-off")
    log.info("airborne at %.0f m", -tm.position_ned_m[2])


async def initial_circle(fl: Flight, radius_m: float = R_M, speed_mps: float = SPEED) -> None:
    """The thesis' initial circle (centre (0, 0), ccw), flown by the autopilot itself: PX4 DO_ORBIT; ArduPlane
    DO_REPOSITION (COMMAND_INT, global frame, param3 radius, param4 != 0 counter-clockwise) at AIRSPEED_CRUISE."""
    if fl.tm.flavor == "ardupilot" and getattr(fl.gcs, "vehicle", "copter") == "plane":
        await fl.gcs.set_param("AIRSPEED_CRUISE", speed_mps, peers=fl.sim)
        lat, lon = fl.tm.home_lat_lon_deg
        await fl.gcs.command_ok(
            1,
            MAV_CMD_DO_REPOSITION,
            (-1.0, 1.0, radius_m, 1.0, 0, 0, ALTITUDE_M),
            frame=6,
            x=round(lat * 1e7),
            y=round(lon * 1e7),
            peers=fl.sim,
        )
        return
    await fl.gcs.command_ok(
        1,
        MAV_CMD_DO_ORBIT,
        (-radius_m, speed_mps, 0, 0, 0, 0, -ALTITUDE_M),
        frame=MAV_FRAME_LOCAL_NED,
        x=0,
        y=0,
        peers=fl.sim,
    )


async def wait_on_circle(
    fl: Flight,
    centre_ne: tuple[float, float],
    radius_m: float,
    speed_mps: float,
    *,
    steady_s: float = 3.0,
    timeout_s: float = 600.0,
    tol_m: float = 5.0,
    speed_tol_mps: float = 1.0,
) -> None:
    """Until the vehicle has been within ``tol_m`` of the circle at +-``speed_tol_mps`` of ``speed_mps`` for
    ``steady_s``."""
    tm = fl.tm
    steady: dict[str, float | None] = {"since": None}

    def on_circle() -> bool:
        p, v = tm.position_ned_m, tm.velocity_ned_mps
        good = (
            abs(math.hypot(p[0] - centre_ne[0], p[1] - centre_ne[1]) - radius_m) < tol_m
            and abs(math.hypot(v[0], v[1]) - speed_mps) < speed_tol_mps
        )
        t = tm.time_boot_ms * 1e-3
        if not good:
            steady["since"] = None
            return False
        if steady["since"] is None:
            steady["since"] = t
        return t - steady["since"] > steady_s  # type: ignore[operator]

    await _until(on_circle, fl.wall(timeout_s) + 10.0, f"the vehicle to settle on the circle r {radius_m:.0f} m")


async def request_orbit(
    fl: Flight, centre_ne: tuple[float, float], radius_m: float, *, direction: str = "either", speed_mps: float = SPEED
) -> int:
    """DO_ORBIT (COMMAND_INT, MAV_FRAME_LOCAL_NED) to the companion; returns the MAV_RESULT."""
    signed = -radius_m if direction == "ccw" else radius_m
    either = -1.0 if direction == "either" else 0.0
    return await fl.gcs.command(
        COMPANION,
        MAV_CMD_DO_ORBIT,
        (signed, speed_mps, 0, either, 0, 0, -ALTITUDE_M),
        frame=MAV_FRAME_LOCAL_NED,
        x=round(centre_ne[0] * 1e4),
        y=round(centre_ne[1] * 1e4),
        peers=fl.comp,
    )


async def request_at_exit_angle(
    fl: Flight,
    exit_angle_deg: float,
    target_centre_ne: tuple[float, float],
    *,
    initial_radius_m: float = R_M,
    target_radius_m: float = R_M,
) -> float:
    """Wait until a request now takes effect at the thesis exit angle on the initial (ccw) circle, then send it.

    Returns the latency budget used (vehicle s). Works whether the autopilot or the companion flies the circle.
    """
    tm = fl.tm
    latency_s = fl.core.latency_s()
    st = thesis_start(exit_angle_deg, initial_radius_m, SPEED)
    phi_target = math.atan2(st.east_m, st.north_m)
    prev: dict[str, float | None] = {"d": None}

    def due() -> bool:
        p, v = tm.position_ned_m, tm.velocity_ned_mps
        speed = math.hypot(v[0], v[1])
        d = _wrap(phase_rad((p[0], p[1]), (0.0, 0.0)) - speed / initial_radius_m * latency_s - phi_target)
        last = prev["d"]
        prev["d"] = d
        return last is not None and last > 0.0 >= d and last < 0.5

    await _until(due, fl.wall(2 * math.pi * initial_radius_m / SPEED + 30.0) + 5.0, "the exit angle", poll_s=0.002)
    result = await request_orbit(fl, target_centre_ne, target_radius_m)
    log.info("orbit request sent (latency budget %.1f s vehicle time): result %d", latency_s, result)
    if result != 0:
        raise DemoFailed(f"companion refused the orbit (MAV_RESULT {result}): {fl.gcs.last_text_from(COMPANION)}")
    return latency_s


async def fly_transfer(
    fl: Flight, *, laps: float = 1.0, radius_m: float = R_M, plans_before: int | None = None
) -> dict[str, Any]:
    """After a request: wait for control, the arrival and ``laps`` laps; returns the flight summary of that plan.
    ``plans_before``: the plan count when the request was sent (default: now)."""
    core, service = fl.core, fl.service
    n_plans = core.plan_index if plans_before is None else plans_before
    await _until(
        lambda: (
            core.plan_index > n_plans
            or core.state is ControlState.IDLE
            or (core.stats.plans_failed > 0 and core.pending is None)
        ),
        fl.wall(core.latency_s() * 4 + 300.0) + 30.0,
        "the plan",
    )
    await _until(lambda: core.state in (ControlState.ACTIVE, ControlState.IDLE), fl.wall(60.0) + 10.0, "control")
    if core.state is not ControlState.ACTIVE or core.plan_index == n_plans:
        raise DemoFailed(f"companion did not take control: {last_error(service)}")
    plan = core.active_plan
    assert plan is not None and plan.samples is not None
    log.info("companion in control: plan %.0f m, %.0f s", plan.length_m or 0.0, plan.duration_s or 0.0)
    speed_hold = core.request.speed_mps if core.request else SPEED
    # the hold ramps from the plan's arrival speed to the asked one (orbit.hold_accel_mps2): a lap takes longer
    # when it arrives slower
    v_end = math.hypot(float(plan.samples.v_north_mps[-1]), float(plan.samples.v_east_mps[-1]))
    ramp_s = abs(speed_hold - v_end) / max(core.cfg.hold_accel_mps2, 1e-3)
    lap_s = laps * 2 * math.pi * radius_m / speed_hold + ramp_s

    def done() -> bool:
        if core.state is not ControlState.ACTIVE:
            raise DemoFailed(f"companion lost control: {last_error(service)}")
        return service.now_s() > core.arrival_s + lap_s + 2.0

    await _until(done, fl.wall((plan.duration_s or 0.0) + lap_s + 60.0) + 30.0, "one lap after arrival")
    return summarise(fl)


def summarise(fl: Flight) -> dict[str, Any]:
    """:func:`companion.metrics.flight_summary` of the active plan, from what the service saw."""
    core, service = fl.core, fl.service
    plan = core.active_plan
    assert plan is not None and plan.samples is not None
    t_start = core.vehicle_time_s(core.active_plan_start_s)
    t_arr = core.vehicle_time_s(core.arrival_s)
    track = list(service.track)
    sess = [s for s, _ in service.setpoint_times_s]
    st = [t for _, t in service.setpoint_times_s]
    req = core.request
    ref = service.setpoint_log  # (t_vehicle, north, east, v_north, v_east) of every setpoint sent
    m = flight_summary(
        track_t_s=[p[0] for p in track],
        track_north_m=[p[1] for p in track],
        track_east_m=[p[2] for p in track],
        t_plan_start_s=t_start,
        t_arrival_s=t_arr,
        circle_centre_ne_m=req.centre_ne_m,
        circle_radius_m=req.radius_m,
        planned_length_m=plan.length_m,
        setpoint_t_s=st,
        setpoint_session=sess,
        solve_time_ms=plan.solve_time_ms,
        ref_t_s=[r[0] for r in ref] if ref else None,
        ref_north_m=[r[1] for r in ref] if ref else None,
        ref_east_m=[r[2] for r in ref] if ref else None,
    )
    s0 = plan.samples
    m["actual_exit_angle_deg"] = math.degrees(math.atan2(float(s0.north_m[0]), float(s0.east_m[0])))
    m["lower_bound_m"] = plan.lower_bound_m
    m["arrival_direction"] = plan.arrival_direction
    m["plan_status"] = plan.status
    m["plans"] = core.plan_index
    return m


def last_error(service: CompanionService) -> str:
    errs = [e.text for e in service.events if e.level in ("warn", "error")]
    return errs[-1] if errs else "no reason logged"


#: The demo's pass criteria, judged the way vehicles fly (issue 10 row 5): a multicopter runs about 1 s behind
#: timed setpoints, so lag is reported, not failed; what fails is leaving the path or the circle.
CROSS_TRACK_P95_MAX_M = 10.0
RADIUS_ERROR_MAX_M = 10.0
LENGTH_ERROR_MAX_PCT = 3.0


def check(m: dict[str, Any]) -> str | None:
    """Why a transfer does not pass, or None.

    Fails when the cross-track error (distance to the streamed path) has a 95th percentile of 10 m or more
    over the transfer, the radius error after one lap is 10 m or more, the lap is not completed, or the length
    flown from passing the plan's start to reaching its end (lag-compensated) is more than 3 % off the plan.
    Without a reference path (older summaries) the time-window length is judged instead.
    """
    failures = []
    xt = (m.get("cross_track_m") or {}).get("p95")
    if "cross_track_m" in m and (xt is None or xt >= CROSS_TRACK_P95_MAX_M):
        failures.append(f"cross-track error p95 {xt} m not under {CROSS_TRACK_P95_MAX_M:g} m")
    err = m.get("arrival_radius_error_m")
    if err is None or err >= RADIUS_ERROR_MAX_M:
        failures.append(f"radius error {err} m not under {RADIUS_ERROR_MAX_M:g} m")
    key = "length_error_path_pct" if "length_error_path_pct" in m else "length_error_pct"
    pct = m.get(key)
    if pct is None or abs(pct) > LENGTH_ERROR_MAX_PCT:
        failures.append(f"flown length off the plan by {pct} %")
    if not m.get("lap_completed"):
        failures.append("lap not completed")
    return "; ".join(failures) or None


#: The copter demo (issue 10 row 2): take off to 30 m, hover, and ask the companion for a circle of 50 m
#: 150 m east at 5 m/s, planned from the hover. The limits come from the autopilot's own parameters
#: (limits.source = "autopilot": PX4 MPC_XY_VEL_MAX / MPC_ACC_HOR, ArduCopter WPNAV_SPEED / WPNAV_ACCEL); these
#: are the fallback for any that do not answer (no minimum speed, no minimum turn radius).
COPTER_LIMITS = VehicleLimits(
    v_min_mps=0.0, v_max_mps=8.0, accel_body_x_mps2=(-2.0, 2.0), accel_body_y_mps2=(-2.0, 2.0), r_min_m=0.0
)
#: The simulated airframe: what the vehicle could do beyond its autopilot's caps.
COPTER_AIRFRAME = VehicleLimits(
    v_min_mps=0.0, v_max_mps=15.0, accel_body_x_mps2=(-5.0, 5.0), accel_body_y_mps2=(-5.0, 5.0), r_min_m=0.0
)
#: The demo plans half the autopilot's velocity cap (6 of PX4's 12 m/s, 5 of ArduCopter's 10): the SITL airframes
#: the simulator flies cannot use the caps while accelerating. PX4's SIH quad has linear drag SIH_KDV / SIH_MASS
#: = 1 /s and MPC_TILTMAX_AIR 45 deg, so at speed v only g tan 45 - v = 9.8 - v m/s^2 is left to accelerate and
#: turn with: the plan's 3 m/s^2 needs v <= 6.8 m/s (at 8.4 m/s it ran 4.3 s late and cut its corners by 7 m).
COPTER_SPEED_MARGIN = 0.5
COPTER_ALTITUDE_M = 30.0
COPTER_CENTRE_NE_M = (0.0, 150.0)
COPTER_RADIUS_M = 50.0
COPTER_SPEED_MPS = 5.0
#: ``--copter-start orbit`` (the autopilot's own orbit about home first) plans from a moving start, which needs
#: no planning from rest: v_min 1 m/s then.
COPTER_MOVING_V_MIN_MPS = 1.0


async def wait_hover(
    fl: Flight, *, steady_s: float = 2.0, max_speed_mps: float = 0.3, timeout_s: float = 120.0
) -> None:
    """Until the vehicle has been slower than ``max_speed_mps`` for ``steady_s`` (vehicle time)."""
    tm = fl.tm
    steady: dict[str, float | None] = {"since": None}

    def still() -> bool:
        v = tm.velocity_ned_mps
        t = tm.time_boot_ms * 1e-3
        if math.hypot(v[0], v[1]) > max_speed_mps:
            steady["since"] = None
            return False
        if steady["since"] is None:
            steady["since"] = t
        return t - steady["since"] > steady_s  # type: ignore[operator]

    await _until(still, fl.wall(timeout_s) + 10.0, "the vehicle to hover")


async def _guided_cruise(fl: Flight, speed_mps: float) -> None:
    """The ground station's own velocity stream (10 Hz, north at ``speed_mps``, MAV_FRAME_LOCAL_NED, velocity
    only: type_mask 0xDC7) to an ArduCopter in GUIDED, until cancelled."""
    from pymavlink.dialects.v20 import common as mavlink

    while True:
        msg = mavlink.MAVLink_set_position_target_local_ned_message(
            fl.tm.time_boot_ms,
            1,
            1,
            MAV_FRAME_LOCAL_NED,
            0xDC7,
            0.0,
            0.0,
            0.0,
            speed_mps,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        )
        fl.gcs.send(msg, peers=fl.sim)
        await asyncio.sleep(fl.wall(0.1))


async def fly_copter(args: Any) -> dict[str, Any]:
    """The copter demo: a transfer from a hover (or, with ``copter_start = "orbit"``, from the autopilot's own
    orbit about home) onto a circle, judged by tracking and radius error."""
    lockstep = args.speedup is None
    k = LOCKSTEP_PACE if lockstep else float(args.speedup)
    wall0_s = time.monotonic()
    start = getattr(args, "copter_start", "hover")
    fallback = COPTER_LIMITS if start == "hover" else replace(COPTER_LIMITS, v_min_mps=COPTER_MOVING_V_MIN_MPS)
    summary: dict[str, Any] = {
        "flavor": args.flavor,
        "vehicle": "copter",
        "exit_angle_deg": None,
        "speedup": None if lockstep else k,
        "lockstep": lockstep,
        "ok": False,
        "failure": None,
        "start": start,
        "circle": {"centre_ne_m": list(COPTER_CENTRE_NE_M), "radius_m": COPTER_RADIUS_M, "speed_mps": COPTER_SPEED_MPS},
    }
    rec_path = args.record or None
    rec = open_recorder(rec_path, connect_addr=getattr(args, "rerun_connect", None))
    try:
        async with flight(
            flavor=args.flavor,
            vehicle="copter",
            speedup=k,
            recorder=rec,
            limits=COPTER_AIRFRAME,
            service_limits=fallback,
            planner=getattr(args, "planner", None),
            limits_source="autopilot",
            autopilot_speed_margin=COPTER_SPEED_MARGIN,
            default_speed_mps=COPTER_SPEED_MPS,
            lockstep=lockstep,
        ) as fl:
            fl.service.keep_setpoints = True
            if getattr(args, "progress", False):
                fl.progress = asyncio.create_task(report_progress(fl, sys.stderr))
            await takeoff(fl, COPTER_ALTITUDE_M)
            if fl.tm.flavor == "ardupilot" and start == "hover":  # a pilot's hover: LOITER, taken from there
                await fl.gcs.command_ok(1, MAV_CMD_DO_SET_MODE, (1.0, 5.0), peers=fl.sim)
            cruise: asyncio.Task[None] | None = None
            if start == "orbit" and fl.tm.flavor == "px4":  # PX4's own orbit about home: a moving start
                await fl.gcs.command_ok(
                    1,
                    MAV_CMD_DO_ORBIT,
                    (-COPTER_RADIUS_M, COPTER_SPEED_MPS, 0, 0, 0, 0, -COPTER_ALTITUDE_M),
                    frame=MAV_FRAME_LOCAL_NED,
                    x=0,
                    y=0,
                    peers=fl.sim,
                )
                # (PX4 orbits a copter at its own speed: 3 m/s in the simulator whatever param2 asks)
                await wait_on_circle(fl, (0.0, 0.0), COPTER_RADIUS_M, COPTER_SPEED_MPS, tol_m=5.0, speed_tol_mps=4.0)
            elif start == "orbit":  # ArduCopter has no DO_ORBIT: the ground station flies it north in GUIDED
                cruise = asyncio.create_task(_guided_cruise(fl, COPTER_SPEED_MPS))
                await _until(
                    lambda: abs(fl.tm.velocity_ned_mps[0] - COPTER_SPEED_MPS) < 0.2,
                    fl.wall(60.0) + 10.0,
                    "the vehicle to cruise",
                )
                await asyncio.sleep(fl.wall(3.0))
            else:
                await wait_hover(fl)
            await _until(lambda: fl.core.limits_read, fl.wall(10.0) + 5.0, "the autopilot's limits")
            if fl.core.limit_problems:
                raise DemoFailed(fl.core.limit_problems[0])
            lim = fl.core.cfg.limits
            summary["limits"] = lim.to_dict()
            rec.log_limits(lim)
            p = fl.tm.position_ned_m
            summary["start_ne_m"] = [p[0], p[1]]
            log.info(
                "hovering at (%.1f, %.1f) %.0f m; limits v_max %.1f m/s, accel %.1f m/s^2 (from the autopilot)",
                p[0],
                p[1],
                -p[2],
                lim.v_max_mps,
                lim.accel_body_x_mps2[1],
            )
            plans_before = fl.core.plan_index
            result = await request_orbit(fl, COPTER_CENTRE_NE_M, COPTER_RADIUS_M, speed_mps=COPTER_SPEED_MPS)
            if result != 0:
                raise DemoFailed(f"companion refused the orbit (MAV_RESULT {result}): {fl.core.last_refusal}")
            if cruise is not None:  # the companion's stream takes over from the ground station's
                await _until(
                    lambda: fl.core.streaming or fl.core.state is ControlState.IDLE,
                    fl.wall(60.0) + 10.0,
                    "the companion's stream",
                )
                cruise.cancel()
            m = await fly_transfer(fl, laps=args.laps, radius_m=COPTER_RADIUS_M, plans_before=plans_before)
            summary.update(m)
            summary["vehicle_s_per_wall_s"] = fl.service.now_s() / (time.monotonic() - wall0_s) if lockstep else k
            summary["failure"] = check(m)
            summary["ok"] = summary["failure"] is None
            summary["recording"] = rec_path
            rec.log_summary(dict(summary))
    except (CompanionError, OSError) as exc:
        summary["failure"] = f"{type(exc).__name__}: {exc}"
    summary["recording"] = rec_path
    summary["recording_status"] = getattr(rec, "status", "off")
    return summary


async def fly(args: Any) -> dict[str, Any]:
    """Fly the demo; returns the summary dict (``ok`` False with ``failure`` when something went wrong)."""
    if getattr(args, "vehicle", "plane") == "copter":
        return await fly_copter(args)
    lockstep = args.speedup is None  # (the default: the simulator's time, as fast as lockstep allows)
    k = LOCKSTEP_PACE if lockstep else float(args.speedup)
    summary: dict[str, Any] = {
        "flavor": args.flavor,
        "vehicle": args.vehicle,
        "exit_angle_deg": args.exit_angle,
        "speedup": None if lockstep else k,
        "lockstep": lockstep,
        "ok": False,
        "failure": None,
    }
    wall0_s = time.monotonic()
    rec_path = args.record or None  # (made absolute by the CLI)
    rec = open_recorder(rec_path, connect_addr=getattr(args, "rerun_connect", None))
    try:
        async with flight(
            flavor=args.flavor,
            vehicle=args.vehicle,
            speedup=k,
            recorder=rec,
            planner=getattr(args, "planner", None),
            limits=plane_airframe(args.vehicle) or DEFAULT_THESIS_LIMITS,
            service_limits=DEFAULT_THESIS_LIMITS,
            lockstep=lockstep,
        ) as fl:
            fl.service.keep_setpoints = True  # the tracking numbers judge the vehicle against them
            if getattr(args, "progress", False):
                fl.progress = asyncio.create_task(report_progress(fl, sys.stderr))
            rec.log_limits(fl.service.cfg.limits)
            start = thesis_start(args.exit_angle, R_M, SPEED)
            target = TargetCircle(north_m=0.0, east_m=TARGET_EAST_M, radius_m=R_M, direction="either")
            calib = asyncio.create_task(
                fl.service.calibrate(
                    Scenario(start=start, circle=target, limits=fl.service.cfg.limits, id="calibration")
                )
            )
            rec.log_circle(
                t_vehicle_s=fl.core.vehicle_time_s(fl.service.now_s()),
                name="initial",
                centre_ne_m=(0.0, 0.0),
                radius_m=R_M,
                direction="ccw",
            )
            if args.flavor == "px4" and args.vehicle == "plane":  # the airframe's trim: the thesis' speed
                await fl.gcs.set_param("FW_AIRSPD_TRIM", SPEED, peers=fl.sim)  # (the service reads it)
            await takeoff(fl)
            # the initial circle: the autopilot's own orbit, ccw, at v_min
            await initial_circle(fl)
            # (ArduPlane's L1 loiter runs wider than asked: radius x EAS2TAS^2 and the capture; SITL ~16 m)
            await wait_on_circle(fl, (0.0, 0.0), R_M, SPEED, tol_m=25.0 if args.flavor == "ardupilot" else 5.0)
            summary["calibration_solve_s"] = await calib
            log.info("on the initial circle; calibration solve %.2f s wall", summary["calibration_solve_s"])
            summary["planning_latency_s"] = await request_at_exit_angle(fl, args.exit_angle, (0.0, TARGET_EAST_M))
            m = await fly_transfer(fl, laps=args.laps)
            summary.update(m)
            summary["vehicle_s_per_wall_s"] = fl.service.now_s() / (time.monotonic() - wall0_s) if lockstep else k
            if getattr(args, "dump", None):
                import numpy as np

                np.savez(
                    args.dump,
                    track=np.array(list(fl.service.track)),
                    setpoints=np.array(fl.service.setpoint_log),
                    t_start=fl.core.vehicle_time_s(fl.core.active_plan_start_s),
                    t_arr=fl.core.vehicle_time_s(fl.core.arrival_s),
                )
            summary["failure"] = check(m)
            summary["ok"] = summary["failure"] is None
            summary["recording"] = rec_path
            rec.log_summary(dict(summary))  # (the service's shutdown flushes and closes the recorder)
    except (CompanionError, OSError) as exc:
        summary["failure"] = f"{type(exc).__name__}: {exc}"
    summary["recording"] = rec_path
    summary["recording_status"] = getattr(rec, "status", "off")
    return summary
