"""The demo flight (see ``companion demo``): simulator subprocess + in-process service + scripted GCS.

Everything the companion does here it does over MAVLink on loopback UDP: the GCS's orbit request goes to
component 191 as a COMMAND_INT DO_ORBIT, the setpoints go to the simulator as SET_POSITION_TARGET_LOCAL_NED.
Times: the service and the simulator both run ``speedup`` times faster than wall time; every number in the
summary is in the vehicle's time.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import os
import re
import signal
import sys
import tempfile
from pathlib import Path
from typing import Any

from companion.dynamics import DEFAULT_THESIS_LIMITS, VehicleLimits
from companion.errors import CompanionError
from companion.metrics import flight_summary
from companion.planner._types import Scenario, StartState, TargetCircle
from companion.service._config import ServiceConfig
from companion.service._offboard import ControlState
from companion.service._recorder import open_recorder
from companion.service._sdnotify import SdNotifier
from companion.service._shell import CompanionService
from companion.service._worker import DEFAULT_PLANNER
from companion.service.client import GcsClient, phase_rad

__all__ = ["fly", "start_sim", "thesis_start"]

_READY = re.compile(r"^sitl-bridge: ready .*local_ports=(\S+)")
MAV_FRAME_LOCAL_NED = 1
MAV_CMD_DO_ORBIT = 34
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_REQUEST_MESSAGE = 512
MAV_CMD_DO_SET_MODE = 176
COMPANION = 191
SPEED = 20.0  # m/s: the thesis' start speed (v_min) and the orbit speed asked for


log = logging.getLogger("companion.demo")


class DemoFailed(CompanionError):
    pass


def thesis_start(exit_angle_deg: float, radius_m: float, speed_mps: float) -> StartState:
    """The thesis' start state at exit angle theta on the initial circle (ccw about (0, 0)), in local NED."""
    th = math.radians(exit_angle_deg)
    # thesis x = east, y = north: position r (cos th, sin th), velocity v (-sin th, cos th)
    return StartState(north_m=radius_m * math.sin(th), east_m=radius_m * math.cos(th),
                      v_north_mps=speed_mps * math.cos(th), v_east_mps=-speed_mps * math.sin(th))


async def start_sim(*, flavor: str, vehicle: str, speedup: float, limits: VehicleLimits,
                    tmpdir: str) -> tuple[asyncio.subprocess.Process, int]:
    """``sitl-bridge sim`` with one udpin endpoint on a free port; returns the process and the port."""
    lim_path = Path(tmpdir) / "limits.json"
    lim_path.write_text(json.dumps(limits.to_dict()))
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "sitl_bridge", "sim", "--flavor", flavor, "--vehicle", vehicle, "--speedup",
        repr(float(speedup)), "--limits", str(lim_path), "--endpoint", "udpin:127.0.0.1:0",
        stdin=asyncio.subprocess.DEVNULL, stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE,
        env=dict(os.environ, PYTHONUNBUFFERED="1"))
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


async def fly(args: Any) -> dict[str, Any]:
    """Fly the demo; returns the summary dict (``ok`` False with ``failure`` when something went wrong)."""
    k = float(args.speedup)
    limits = DEFAULT_THESIS_LIMITS
    summary: dict[str, Any] = {"flavor": args.flavor, "vehicle": args.vehicle, "exit_angle_deg": args.exit_angle,
                               "speedup": k, "ok": False, "failure": None}
    rec_path = args.record or None  # (made absolute by the CLI)
    rec = open_recorder(rec_path) if rec_path else open_recorder(None)
    with tempfile.TemporaryDirectory(prefix="companion-demo-") as tmp:
        proc, port = await start_sim(flavor=args.flavor, vehicle=args.vehicle, speedup=k, limits=limits, tmpdir=tmp)
        cfg = ServiceConfig(endpoint=f"udpout:127.0.0.1:{port}", speedup=k, limits=limits, allowed_gcs_ids=(255,),
                            default_speed_mps=SPEED, altitude_min_m=5.0, latency_min_s=3.0, latency_factor=1.5, latency_margin_s=1.0,
                            position_timeout_s=1.5)
        service = CompanionService(cfg, planner=getattr(args, "planner", None) or DEFAULT_PLANNER, recorder=rec,
                                   notifier=SdNotifier(None))
        service.keep_setpoints = bool(getattr(args, "dump", None))
        gcs = GcsClient(vehicle=args.vehicle)
        try:
            await service.start()
            rec.log_limits(limits)
            await _fly(args, service, gcs, port, summary)
            summary["ok"] = summary["failure"] is None
        except (CompanionError, OSError) as exc:
            summary["failure"] = f"{type(exc).__name__}: {exc}"
        finally:
            with contextlib.suppress(Exception):
                rec.log_summary({k_: v for k_, v in summary.items() if k_ != "recording_status"})
            await service.shutdown("demo finished")
            await gcs.close()
            await _stop_sim(proc)
        summary["recording"] = rec_path
        summary["recording_status"] = getattr(rec, "status", "off")
    return summary


async def _fly(args: Any, service: CompanionService, gcs: GcsClient, port: int, summary: dict[str, Any]) -> None:
    k = float(args.speedup)
    sim = [("127.0.0.1", port)]
    comp = [("127.0.0.1", service.transport.local_port)]  # type: ignore[attr-defined]
    await gcs.start(sim + comp, heartbeat_period_s=max(1.0 / k, 0.05))
    tm = gcs.tm
    start = thesis_start(args.exit_angle, 500.0, SPEED)
    circle = TargetCircle(north_m=0.0, east_m=1500.0, radius_m=500.0, direction="either")
    calib = asyncio.create_task(service.calibrate(Scenario(start=start, circle=circle, limits=service.cfg.limits,
                                                           id="calibration")))
    await _until(lambda: tm.flavor is not None and tm.position_ned_m is not None, 15.0, "the vehicle's heartbeat")
    await gcs.command_ok(1, MAV_CMD_REQUEST_MESSAGE, (242,), peers=sim)
    await _until(lambda: tm.home_alt_m is not None, 5.0, "HOME_POSITION")
    assert tm.home_alt_m is not None
    log.info("vehicle up (%s, mode %s): arming and taking off", tm.flavor, tm.mode)
    await gcs.command_ok(1, MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), peers=sim)
    await gcs.command_ok(1, MAV_CMD_NAV_TAKEOFF, (0, 0, 0, math.nan, math.nan, math.nan, tm.home_alt_m + 100.0),
                         peers=sim)
    await _until(lambda: tm.landed_state == 2 and tm.position_ned_m is not None and -tm.position_ned_m[2] > 95.0,
                 300.0 / k + 10.0, "the take-off")
    log.info("airborne at %.0f m: orbiting the initial circle", -tm.position_ned_m[2])  # type: ignore[index]
    # the initial circle: the autopilot's own orbit, ccw (radius < 0), at v_min
    await gcs.command_ok(1, MAV_CMD_DO_ORBIT, (-500.0, SPEED, 0, 0, 0, 0, -100.0), frame=MAV_FRAME_LOCAL_NED,
                         x=0, y=0, peers=sim)
    steady = {"since": None}

    def on_circle() -> bool:
        p, v = tm.position_ned_m, tm.velocity_ned_mps
        if p is None:
            return False
        good = abs(math.hypot(p[0], p[1]) - 500.0) < 5.0 and abs(math.hypot(v[0], v[1]) - SPEED) < 1.0
        t = tm.time_boot_ms * 1e-3
        if not good:
            steady["since"] = None
            return False
        if steady["since"] is None:
            steady["since"] = t
        return t - steady["since"] > 3.0

    await _until(on_circle, 600.0 / k + 10.0, "the vehicle to settle on the initial circle")
    log.info("on the initial circle; waiting for the planner calibration")
    summary["calibration_solve_s"] = await calib
    log.info("calibration solve %.2f s wall", summary["calibration_solve_s"])
    # time the request so that the plan takes effect at the exit angle (ccw: the phase decreases at v / r)
    latency_s = service.core.latency_s()
    phi_target = math.atan2(start.east_m, start.north_m)
    prev = {"d": None}

    def due() -> bool:
        p, v = tm.position_ned_m, tm.velocity_ned_mps
        assert p is not None
        speed = math.hypot(v[0], v[1])
        d = _wrap(phase_rad((p[0], p[1]), (0.0, 0.0)) - speed / 500.0 * latency_s - phi_target)
        fire = prev["d"] is not None and prev["d"] > 0.0 >= d and prev["d"] < 0.5
        prev["d"] = d
        return fire

    await _until(due, (2 * math.pi * 500.0 / SPEED + 30.0) / k + 5.0, "the exit angle", poll_s=0.002)
    result = await gcs.command(COMPANION, MAV_CMD_DO_ORBIT, (500.0, SPEED, 0, -1.0, 0, 0, -100.0),
                               frame=MAV_FRAME_LOCAL_NED, x=0, y=round(1500.0 * 1e4), peers=comp)
    log.info("orbit request sent (latency budget %.1f s vehicle time)", latency_s)
    if result != 0:
        raise DemoFailed(f"companion refused the orbit (MAV_RESULT {result}): {gcs.last_text_from(COMPANION)}")
    core = service.core
    budget_wall = (latency_s * 4 + 600.0) / k + 60.0
    await _until(lambda: core.state in (ControlState.ACTIVE, ControlState.IDLE), budget_wall, "the transfer to start")
    if core.state is not ControlState.ACTIVE:
        raise DemoFailed(f"companion did not take control: {_last_error(service)}")
    plan = core.active_plan
    assert plan is not None and core.arrival_s is not None and core.active_plan_start_s is not None
    log.info("companion in control: plan %.0f m, %.0f s", plan.length_m or 0.0, plan.duration_s or 0.0)
    speed_hold = core.request.speed_mps if core.request else SPEED
    lap_s = args.laps * 2 * math.pi * 500.0 / speed_hold

    def done() -> bool:
        if core.state is not ControlState.ACTIVE:
            raise DemoFailed(f"companion lost control: {_last_error(service)}")
        assert core.arrival_s is not None
        return service.now_s() > core.arrival_s + lap_s + 2.0

    await _until(done, ((plan.duration_s or 0.0) + lap_s + 60.0) / k + 30.0, "one lap after arrival")
    plan = core.active_plan
    assert plan is not None and plan.samples is not None and core.active_plan_start_s is not None
    t_start = core.vehicle_time_s(core.active_plan_start_s)
    t_arr = core.vehicle_time_s(core.arrival_s)
    track = list(service.track)
    sess = [s for s, _ in service.setpoint_times_s]
    st = [t for _, t in service.setpoint_times_s]
    centre = core.request.centre_ne_m if core.request else (0.0, 1500.0)
    m = flight_summary(track_t_s=[p[0] for p in track], track_north_m=[p[1] for p in track],
                       track_east_m=[p[2] for p in track], t_plan_start_s=t_start, t_arrival_s=t_arr,
                       circle_centre_ne_m=centre, circle_radius_m=500.0, planned_length_m=plan.length_m,
                       setpoint_t_s=st, setpoint_session=sess, solve_time_ms=plan.solve_time_ms)
    summary.update(m)
    if getattr(args, "dump", None):
        import numpy as np

        np.savez(args.dump, track=np.array(track), t_start=t_start, t_arr=t_arr,
                 setpoints=np.array(service.setpoint_log), offset=core.vehicle_time_s(0.0))
    s0 = plan.samples
    summary["actual_exit_angle_deg"] = math.degrees(math.atan2(float(s0.north_m[0]), float(s0.east_m[0])))
    summary["lower_bound_m"] = plan.lower_bound_m
    summary["arrival_direction"] = plan.arrival_direction
    summary["plan_status"] = plan.status
    summary["plans"] = core.plan_index
    summary["planning_latency_s"] = latency_s
    failures = []
    err = m["arrival_radius_error_m"]
    if err is None or err >= 10.0:
        failures.append(f"radius error {err} m not under 10 m")
    pct = m["length_error_pct"]
    if pct is None or abs(pct) > 3.0:
        failures.append(f"flown length off the plan by {pct} %")
    summary["failure"] = "; ".join(failures) or None


def _last_error(service: CompanionService) -> str:
    errs = [e.text for e in service.events if e.level in ("warn", "error")]
    return errs[-1] if errs else "no reason logged"

