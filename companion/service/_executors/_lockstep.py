"""Fly a transfer through the simulator's autopilot in lockstep (no sockets, no wall clock) and measure it.

The companion's real sans-I/O core and codec on one side, :class:`sitl_bridge.autopilot.Autopilot` (PX4's
fixed-wing offboard or ArduPlane's GUIDED model, :mod:`sitl_bridge._response`) on the other, MAVLink bytes in
between, and one simulated clock stepped at the companion's setpoint period: every figure is deterministic on a
busy machine. A scripted ground station arms, takes off, puts the plane on an initial circle with the autopilot's
own orbit/loiter and then asks the companion for the target circle; the plan is made at once (the planner is a
plain function here) and the vehicle's *truth* position is what is measured:

- transfer: the distance from the planned path (the polyline of the plan's samples) while the aircraft is still
  before the transfer's end (its projection on the path), max and mean;
- circle: ``| |p - c| - R |`` over one lap from the moment it passed the transfer's end, max and mean;
- flown length of the transfer vs planned.

``python -m companion.service._executors._lockstep`` prints the table of the README's results (see there).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from companion.dynamics import VehicleLimits
from companion.planner import Plan, Scenario
from companion.service._config import ServiceConfig
from companion.service._core import CompanionCore, StartPlanning
from companion.service._executors import Executor
from companion.service._executors._path import project, sample_segment
from companion.service._schedule import PlanSegment

__all__ = ["TEST_AIRFRAME", "FlightResult", "fly"]

#: A small fixed-wing for quick, deterministic runs: 14..26 m/s, +-4 m/s^2, 150 m turn radius.
TEST_AIRFRAME = VehicleLimits(
    v_min_mps=14.0, v_max_mps=26.0, accel_body_x_mps2=(-3.0, 3.0), accel_body_y_mps2=(-4.0, 4.0), r_min_m=150.0
)
DT_S = 0.05
ALTITUDE_M = 100.0
GCS = (255, 190)
COMPANION = 191


@dataclass
class FlightResult:
    flavor: str
    executor: str
    planned_speed_mps: float | None
    flown_speed_mps: float
    transfer_max_m: float = math.nan
    transfer_mean_m: float = math.nan
    circle_max_m: float = math.nan
    circle_mean_m: float = math.nan
    planned_length_m: float = math.nan
    flown_length_m: float = math.nan
    arrived: bool = False
    arrived_radius_error_m: float = math.nan
    #: after the companion died: the last lap's mean | |p - c| - R | about the safe loiter circle, and the
    #: farthest the aircraft got from its centre
    loiter_error_m: float = math.nan
    max_distance_from_centre_m: float = math.nan
    #: the last lap's centre (its positions' mean) from the safe point, and its mean radius about that centre
    loiter_centre_error_m: float = math.nan
    loiter_radius_m: float = math.nan
    events: list[str] = field(default_factory=list)
    track: list[tuple[float, float, float]] = field(default_factory=list)


class _Gcs:
    def __init__(self) -> None:
        from pymavlink.dialects.v20 import common as mavlink

        self.mav = mavlink.MAVLink(None, srcSystem=GCS[0], srcComponent=GCS[1])

    def long(self, target_comp: int, command: int, params: tuple[float, ...]) -> bytes:
        p = (list(params) + [0.0] * 7)[:7]
        return bytes(self.mav.command_long_encode(1, target_comp, command, 0, *p).pack(self.mav))

    def int_(
        self, target_comp: int, command: int, frame: int, params: tuple[float, ...], x: int, y: int, z: float
    ) -> bytes:
        p = (list(params) + [0.0] * 4)[:4]
        return bytes(self.mav.command_int_encode(1, target_comp, frame, command, 0, 0, *p, x, y, z).pack(self.mav))

    def param_set(self, name: str, value: float) -> bytes:
        return bytes(self.mav.param_set_encode(1, 1, name.encode(), value, 9).pack(self.mav))


class _Loop:
    """The companion and the autopilot wired together, one clock."""

    def __init__(
        self,
        flavor: str,
        limits: VehicleLimits,
        planner: Callable[[Scenario], Plan],
        executor: Executor | None,
        airframe: VehicleLimits | None = None,
        **cfg: Any,
    ) -> None:
        from companion.service._codec import MavlinkCodec
        from sitl_bridge.autopilot import Autopilot, AutopilotConfig
        from sitl_bridge.vehicle import VehicleConfig

        vcfg = VehicleConfig(kind="plane", limits=airframe or limits)
        self.ap = Autopilot(AutopilotConfig(flavor=flavor, vehicle=vcfg))  # type: ignore[arg-type]
        base: dict[str, Any] = dict(
            limits=limits,
            speedup=1.0,
            allowed_gcs_ids=(GCS[0],),
            latency_min_s=2.0,
            expected_solve_s=0.1,
            altitude_min_m=5.0,
        )
        base.update(cfg)
        self.core = CompanionCore(ServiceConfig(**base))
        if executor is not None:  # pin the executor (the old time-indexed stream, for comparison)
            self.core._executor = executor
            self.core._executor_key = (flavor, "plane")
        self.codec = MavlinkCodec(system_id=1, component_id=COMPANION)
        self.gcs = _Gcs()
        self.planner = planner
        self.t = 0.0
        self.next_hb = 0.0
        self.log: list[str] = []

    def _deliver_to_companion(self, frames: list[bytes]) -> None:
        for data in frames:
            for ev in self.codec.decode(data):
                self._apply(self.core.handle(ev, self.t))

    def _apply(self, outs: list[Any]) -> None:
        from companion.service._core import CircleSet, Log, PlanStarted

        for o in outs:
            if isinstance(o, StartPlanning):
                plan = self.planner(o.scenario)
                self._apply(self.core.plan_done(o.plan_id, plan, self.t, solve_wall_s=0.01))
            elif isinstance(o, Log):
                self.log.append(f"{self.t:7.2f} {o.kind}: {o.text}")
            elif isinstance(o, PlanStarted | CircleSet):
                continue  # (for the recorder)
            else:
                self.ap.receive(self.codec.encode(o), self.t)

    def to_autopilot(self, data: bytes) -> None:
        self.ap.receive(data, self.t)

    def to_companion(self, data: bytes) -> None:
        self._deliver_to_companion([data])

    def step(self) -> None:
        self.t = round(self.t + DT_S, 9)
        self.ap.advance(self.t)
        frames = self.ap.data_to_send()
        self._deliver_to_companion(frames)
        if self.t >= self.next_hb:
            self.next_hb = self.t + 1.0
            self._apply(self.core.on_heartbeat_timer(self.t))
        self._apply(self.core.on_setpoint_timer(self.t))

    def run_until(self, pred: Callable[[], bool], timeout_s: float, what: str) -> None:
        end = self.t + timeout_s
        while not pred():
            if self.t > end:
                raise TimeoutError(f"{what} not within {timeout_s:.0f} s (t {self.t:.1f}); log: {self.log[-5:]}")
            self.step()

    def run(self, seconds: float, each: Callable[[], None] | None = None) -> None:
        end = self.t + seconds
        while self.t < end - 1e-9:
            self.step()
            if each is not None:
                each()


def _takeoff_and_circle(lp: _Loop, flavor: str, initial_radius_m: float) -> None:
    ap = lp.ap
    lp.run(1.0)
    if flavor == "px4":
        lp.to_autopilot(lp.gcs.long(1, 400, (1.0,)))
        lp.to_autopilot(lp.gcs.long(1, 22, (0, 0, 0, math.nan, math.nan, math.nan, ap.home.alt_m + ALTITUDE_M)))
        lp.run_until(lambda: -ap.state.position_ned_m[2] > ALTITUDE_M - 2.0, 200.0, "the take-off")
        lp.to_autopilot(lp.gcs.int_(1, 34, 1, (-initial_radius_m, math.nan, 0, 0), 0, 0, -ALTITUDE_M))
    else:
        lp.to_autopilot(lp.gcs.param_set("TKOFF_ALT", ALTITUDE_M))
        lp.to_autopilot(lp.gcs.long(1, 176, (1.0, 13.0)))  # TAKEOFF mode
        lp.to_autopilot(lp.gcs.long(1, 400, (1.0,)))
        lp.run_until(lambda: -ap.state.position_ned_m[2] > ALTITUDE_M - 2.0, 200.0, "the take-off")
        from sitl_bridge.protocol import global_from_local

        lat, lon, _ = global_from_local(ap.home, 0.0, 0.0, 0.0)
        lp.to_autopilot(
            lp.gcs.int_(1, 192, 6, (-1.0, 1.0, initial_radius_m, 1.0), round(lat * 1e7), round(lon * 1e7), ALTITUDE_M)
        )

    def on_circle() -> bool:
        n, e, _ = ap.state.position_ned_m
        return abs(math.hypot(n, e) - initial_radius_m) < 5.0

    lp.run_until(on_circle, 600.0, "the initial circle")
    lp.run(20.0)


def fly(
    *,
    flavor: str = "px4",
    planner: Callable[[Scenario], Plan] | None = None,
    limits: VehicleLimits = TEST_AIRFRAME,
    trim_mps: float = 20.0,
    planned_mps: float | None = None,
    executor: Executor | None = None,
    initial_radius_m: float = 200.0,
    target_centre_ne_m: tuple[float, float] = (0.0, 700.0),
    target_radius_m: float = 200.0,
    direction: str = "either",
    laps: float = 1.0,
    keep_track: bool = False,
    die_after_s: float | None = None,
    deadman: bool = True,
    after_death_s: float = 240.0,
    airframe: VehicleLimits | None = None,
    params: dict[str, float] | None = None,
) -> FlightResult:
    """Fly one transfer; ``trim_mps`` is what the aircraft flies, ``planned_mps`` what the companion plans at
    (default: the trim). PX4: the service reads FW_AIRSPD_TRIM = ``planned_mps`` from the autopilot, then the
    simulated aircraft's trim is moved to ``trim_mps`` behind its back (wind, a miscalibrated airspeed sensor).

    ArduPlane flies the speed CHANGE_SPEED asks; to fly it at another speed than planned its AIRSPEED_CRUISE is
    ``trim_mps`` and AIRSPEED_MIN/MAX exclude the planned speed (CHANGE_SPEED is then FAILED, as ArduPlane does).

    ``airframe``: the simulated aircraft's own limits when they differ from the planner's ``limits``.
    ``params``: autopilot parameters the ground station sets (PARAM_SET) before take-off, e.g. NPFG_PERIOD.

    ``die_after_s``: the companion stops dead that long after the plan took effect (no more ticks, no release
    from it); with ``deadman`` its watchdog's release (the executor's, as the watchdog process holds it) reaches
    the autopilot :data:`companion.service._executors._deadman.DEFAULT_TIMEOUT_S` later; then the aircraft is
    watched for ``after_death_s``.
    """
    if planner is None:
        planner = _dubins_at_start_speed
    planned = trim_mps if planned_mps is None else planned_mps
    lp = _Loop(flavor, limits, planner, executor, airframe, default_speed_mps=planned)
    for name, value in (params or {}).items():
        lp.to_autopilot(lp.gcs.param_set(name, value))
    if flavor == "px4":  # the service reads FW_AIRSPD_TRIM (the planned speed); the aircraft flies trim_mps
        lp.to_autopilot(lp.gcs.param_set("FW_AIRSPD_TRIM", planned))
    _takeoff_and_circle(lp, flavor, initial_radius_m)
    core = lp.core
    if flavor == "px4":
        assert core.cruise_mps == planned, "the service did not read FW_AIRSPD_TRIM"
        lp.ap.params["FW_AIRSPD_TRIM"] = trim_mps  # (no PARAM_VALUE: an aircraft not flying what it reports)
    elif planned != trim_mps:  # (behind the service's back too: it read the airspeed range at link-up)
        lp.ap.params["AIRSPEED_CRUISE"] = trim_mps
        lp.ap.params["AIRSPEED_MIN" if planned < trim_mps else "AIRSPEED_MAX"] = 0.5 * (planned + trim_mps)
    signed = -target_radius_m if direction == "ccw" else target_radius_m
    lp.to_companion(
        lp.gcs.int_(
            COMPANION,
            34,
            1,
            (signed, planned, 0, -1.0 if direction == "either" else 0.0),
            round(target_centre_ne_m[0] * 1e4),
            round(target_centre_ne_m[1] * 1e4),
            -ALTITUDE_M,
        )
    )
    lp.run_until(lambda: core.active_plan is not None and core.state.name == "ACTIVE", 60.0, "control")
    seg = next(s for s in core.schedule.segments if isinstance(s, PlanSegment))
    path = sample_segment(seg)
    res = FlightResult(flavor, core.executor.name, core.plan_speed_mps, trim_mps, planned_length_m=path.length_m)
    track: list[tuple[float, float, float]] = []
    lp.run(0.0)
    s_hint = 0.0
    transfer_err: list[float] = []
    circle_err: list[float] = []
    flown = 0.0
    prev: tuple[float, float] | None = None
    t_end_transfer: float | None = None
    lap_s = laps * 2 * math.pi * target_radius_m / trim_mps
    c = core.request.centre_ne_m if core.request else target_centre_ne_m
    limit_s = seg.duration_s * 3 + lap_s + 60.0
    t0 = lp.t
    while lp.t - t0 < limit_s:
        if die_after_s is not None and lp.t - seg.t0_s >= die_after_s:
            _die(lp, res, c, target_radius_m, deadman=deadman, after_s=after_death_s)
            break
        lp.step()
        if core.state.name != "ACTIVE":
            res.events.append(f"control lost at {lp.t:.1f}: {lp.log[-3:]}")
            break
        n, e, _ = lp.ap.state.position_ned_m
        track.append((lp.t, n, e))
        if t_end_transfer is None:
            if lp.t < seg.t0_s:
                continue
            pt = project(path, (n, e), s_hint_m=s_hint)
            s_hint = max(s_hint, pt.s_m)
            if prev is not None:
                flown += math.hypot(n - prev[0], e - prev[1])
            prev = (n, e)
            if pt.s_m >= path.length_m - 0.5:
                t_end_transfer = lp.t
                continue
            transfer_err.append(abs(pt.cross_track_m))
        else:
            circle_err.append(abs(math.hypot(n - c[0], e - c[1]) - target_radius_m))
            if lp.t - t_end_transfer >= lap_s:
                break
    res.flown_length_m = flown
    if transfer_err:
        res.transfer_max_m, res.transfer_mean_m = float(np.max(transfer_err)), float(np.mean(transfer_err))
    if circle_err:
        res.circle_max_m, res.circle_mean_m = float(np.max(circle_err)), float(np.mean(circle_err))
    res.arrived = any("arrived on the circle" in x for x in lp.log)
    res.events += [x for x in lp.log if "arrived" in x or "error" in x]
    if keep_track:
        res.track = track
    return res


def _die(
    lp: _Loop, res: FlightResult, centre: tuple[float, float], radius_m: float, *, deadman: bool, after_s: float
) -> None:
    from companion.service._executors._deadman import DEFAULT_TIMEOUT_S

    core = lp.core
    release = [lp.codec.encode(c) for c in core.executor.release(core._exec_input(lp.t))]  # what the watchdog holds
    res.events.append(f"companion died at {lp.t:.1f}")
    t_release = lp.t + DEFAULT_TIMEOUT_S
    end = lp.t + after_s
    far = 0.0
    last: list[float] = []
    lap: list[tuple[float, float]] = []
    lap_s = 2 * math.pi * radius_m / max(res.flown_speed_mps, 1.0)
    while lp.t < end:
        lp.t = round(lp.t + DT_S, 9)
        lp.ap.advance(lp.t)
        lp.ap.data_to_send()  # into the void
        if deadman and release and lp.t >= t_release:
            for data in release:
                lp.ap.receive(data, lp.t)
            release = []
        n, e, _ = lp.ap.state.position_ned_m
        d = math.hypot(n - centre[0], e - centre[1])
        far = max(far, d)
        if lp.t >= end - lap_s:
            last.append(abs(d - radius_m))
            lap.append((n, e))
    res.loiter_error_m = float(np.mean(last)) if last else math.nan
    if len(lap) > 10:  # the circle through the last lap (least squares: x^2 + y^2 = 2 a x + 2 b y + c)
        pts = np.array(lap)
        m = np.column_stack([2 * pts[:, 0], 2 * pts[:, 1], np.ones(len(pts))])
        (a, b, c0), *_ = np.linalg.lstsq(m, (pts**2).sum(axis=1), rcond=None)
        res.loiter_centre_error_m = float(math.hypot(a - centre[0], b - centre[1]))
        res.loiter_radius_m = float(math.sqrt(c0 + a * a + b * b))
    res.max_distance_from_centre_m = far


def _dubins_at_start_speed(scenario: Scenario) -> Plan:
    """The analytic shortest path (companion.baselines), flown at the start's speed (the speed planned at)."""
    from companion.baselines import plan_dubins

    lim = scenario.limits
    speed = min(max(scenario.start.speed_mps, lim.v_min_mps), lim.v_max_mps)
    return plan_dubins(scenario, sample_dt_s=0.5, speed_mps=speed)


def _executor_named(name: str, limits: VehicleLimits) -> Executor | None:
    from companion.service._executors import Px4FixedWingExecutor, TimeExecutor

    if name == "time":
        return TimeExecutor()
    if name == "lookahead":
        return Px4FixedWingExecutor(strategy="lookahead")
    return None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m companion.service._executors._lockstep",
        description="cross-track figures of each executor in the simulator's models",
    )
    ap.add_argument("--flavor", choices=("px4", "ardupilot"), nargs="+", default=["px4", "ardupilot"])
    ap.add_argument("--trim", type=float, default=20.0, help="the speed the aircraft flies, m/s")
    ap.add_argument(
        "--planned", type=float, nargs="+", default=[17.0, 20.0, 23.0], help="speeds the companion plans at, m/s"
    )
    args = ap.parse_args(argv)
    print("flavor     executor            planned flown  transfer max/mean  circle max/mean  length flown/plan")
    for flavor in args.flavor:
        names = ("time", "lookahead", "default") if flavor == "px4" else ("default",)
        for name in names:
            for planned in args.planned:
                r = fly(
                    flavor=flavor,
                    trim_mps=args.trim,
                    planned_mps=planned,
                    executor=_executor_named(name, TEST_AIRFRAME),
                )
                print(
                    f"{flavor:10s} {r.executor:18s} {planned:7.1f} {r.flown_speed_mps:5.1f}  "
                    f"{r.transfer_max_m:7.1f} / {r.transfer_mean_m:5.1f}    {r.circle_max_m:6.1f} / "
                    f"{r.circle_mean_m:5.1f}   {r.flown_length_m:6.0f} / {r.planned_length_m:4.0f}"
                    + ("" if r.arrived else "  (no arrival)")
                    + (f"  {r.events[0]}" if r.events and "lost" in r.events[0] else "")
                )
                sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
