"""`companion demo`: the thesis transfer flown end to end against the loopback simulator.

Starts ``sitl-bridge sim --flavor px4 --vehicle plane`` with the thesis' limits as a subprocess, runs the
companion service in this process on its link, and plays the ground station: arm, take off, put the plane on
the thesis' initial circle (centre (0, 0), 500 m, ccw) with the autopilot's own DO_ORBIT, then ask the
*companion* (DO_ORBIT to component 191 over MAVLink) for the target circle (thesis x = 1500 m, i.e. 1500 m
east; 500 m; either direction) timed so that the plan takes effect at the exit angle. It flies the transfer and
one lap of the orbit, prints a summary and exits 0, or 1 if the transfer failed.

Thesis frame: x = east, y = north; exit angle theta puts the start at north = r sin(theta), east = r cos(theta).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

HELP = "fly the thesis transfer against the loopback simulator and print a summary"
DEFAULT_LOG_LEVEL = "error"  # the summary is the output; -v logs progress
LOG_FORMAT = "%(relativeCreated)7.0f ms %(name)s: %(message)s"

DEFAULT_EXIT_ANGLE_DEG = -30.0
ALTITUDE_M = 100.0
R_M = 500.0
TARGET_EAST_M = 1500.0
SPEED_MPS = 20.0


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--speedup",
        type=float,
        default=None,
        metavar="K",
        help="run the simulation (and the service's clock) K times faster than wall time; default: "
        "lockstep, the simulator's own time, as fast as the machine allows",
    )
    parser.add_argument(
        "--exit-angle",
        type=float,
        default=DEFAULT_EXIT_ANGLE_DEG,
        metavar="DEG",
        help=f"thesis exit angle on the initial circle, degrees (default {DEFAULT_EXIT_ANGLE_DEG:g})",
    )
    parser.add_argument("--summary-json", metavar="FILE", help="also write the summary as JSON")
    parser.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="a progress line on stderr every 2 s: vehicle time, mode, the companion's state, the "
        "distance to the asked circle (default: when stderr is a terminal)",
    )
    parser.add_argument(
        "--record",
        metavar="FILE.rrd",
        default="companion-demo.rrd",
        help="Rerun recording of the flight (default companion-demo.rrd; '' for none)",
    )
    parser.add_argument(
        "--rerun-connect", metavar="ADDR", help="also stream the recording live to a Rerun viewer at HOST:PORT"
    )
    parser.add_argument(
        "--flavor",
        choices=("px4", "ardupilot"),
        default="px4",
        help="the simulated autopilot (default px4; an ArduPilot plane is flown with GUIDED heading commands)",
    )
    parser.add_argument(
        "--vehicle",
        choices=("plane", "copter"),
        default="plane",
        help="plane: the thesis transfer from the initial circle; copter: a transfer from a hover "
        "at 30 m onto a 50 m circle 150 m east at 5 m/s, limits read from the autopilot "
        "(default plane)",
    )
    parser.add_argument("--copter-start", choices=("hover", "orbit"), default="hover", help=argparse.SUPPRESS)
    parser.add_argument("--planner", default=None, help=argparse.SUPPRESS)  # module:function, for tests
    parser.add_argument("--dump", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--laps", type=float, default=1.0, help=argparse.SUPPRESS)


def run(args: argparse.Namespace) -> int:
    import asyncio

    from companion.errors import ConfigError

    if args.speedup is not None and not 0.1 <= args.speedup <= 50.0:
        raise ConfigError("--speedup", f"must be in [0.1, 50], got {args.speedup:g}")
    if not math.isfinite(args.exit_angle) or not -180.0 <= args.exit_angle <= 360.0:
        raise ConfigError("--exit-angle", f"must be a finite angle in [-180, 360] degrees, got {args.exit_angle}")
    import os

    from companion.service.demo import fly

    args.record = os.path.abspath(args.record) if args.record else None
    if args.progress is None:
        args.progress = sys.stderr.isatty()
    summary = asyncio.run(fly(args))
    if args.summary_json:
        with open(args.summary_json, "w", encoding="utf-8") as f:
            json.dump(summary, f, indent=2, sort_keys=True)
            f.write("\n")
    _print(summary)
    return 0 if summary.get("ok") else 1


def _print(s: dict) -> None:  # type: ignore[type-arg]
    def f(x: object, fmt: str = ".1f") -> str:
        return "n/a" if x is None else format(x, fmt)

    iv = s.get("setpoint_interval_ms") or {}
    if s.get("vehicle") == "copter":
        c, st, lim = s.get("circle") or {}, s.get("start_ne_m"), s.get("limits") or {}
        start = f"({f(st[0])}, {f(st[1])})" if st else "n/a"
        how = "a hover" if s.get("start") == "hover" else "the autopilot's orbit"
        print(
            f"companion demo: {s['flavor']} copter, transfer from {how} at {start} onto r "
            f"{f(c.get('radius_m'), '.0f')} m about {tuple(c.get('centre_ne_m') or ())} at "
            f"{f(c.get('speed_mps'), 'g')} m/s, "
            + (
                f"lockstep ({f(s.get('vehicle_s_per_wall_s'))}x real time)"
                if s.get("lockstep")
                else f"speedup {s['speedup']:g}"
            )
        )
        if lim:
            print(
                f"  limits             v_max {f(lim.get('v_max_mps'))} m/s, accel "
                f"{f((lim.get('accel_body_x_mps2') or [None, None])[1])} m/s^2 (from the autopilot's parameters)"
            )
    else:
        print(
            f"companion demo: {s['flavor']} {s['vehicle']}, thesis transfer from exit angle "
            f"{f(s['exit_angle_deg'])} deg (flown from {f(s.get('actual_exit_angle_deg'))} deg), "
            + (
                f"lockstep ({f(s.get('vehicle_s_per_wall_s'))}x real time)"
                if s.get("lockstep")
                else f"speedup {s['speedup']:g}"
            )
        )
    print(
        f"  planned length     {f(s.get('planned_length_m'))} m (lower bound {f(s.get('lower_bound_m'))} m, "
        f"solve {f(s.get('solve_time_ms'), '.0f')} ms, {s.get('plans', 0)} plan(s))"
    )
    print(
        f"  flown length       {f(s.get('flown_length_m'))} m ({f(s.get('length_error_pct'), '+.2f')} %, "
        "over the plan's time window)"
    )
    print(f"  arrival direction  {s.get('arrival_direction') or 'n/a'}")
    xt, lag = s.get("cross_track_m") or {}, s.get("along_track_lag_s") or {}
    print(
        f"  along the path     {f(s.get('flown_length_path_m'))} m ({f(s.get('length_error_path_pct'), '+.2f')} %, "
        "from passing the plan's start to reaching its end)"
    )
    print(
        f"  cross-track error  mean {f(xt.get('mean'), '.2f')} m, p95 {f(xt.get('p95'), '.2f')} m, "
        f"max {f(xt.get('max'), '.2f')} m (distance to the streamed path)"
    )
    print(
        f"  along-track lag    mean {f(lag.get('mean'), '.2f')} s, max {f(lag.get('max'), '.2f')} s "
        f"({f((s.get('along_track_lag_m') or {}).get('mean'))} m mean) behind the timed setpoints"
    )
    print(
        f"  radius error       {f(s.get('arrival_radius_error_m'), '.2f')} m after one lap "
        f"(max {f(s.get('radius_error_max_m'), '.2f')} m over the lap)"
    )
    print(
        f"  setpoint interval  p50 {f(iv.get('p50'))} ms, p99 {f(iv.get('p99'))} ms, max {f(iv.get('max'))} ms "
        f"(vehicle time, n={iv.get('n', 0)})"
    )
    print(f"  recording          {s.get('recording') or 'none'} ({s.get('recording_status')})")
    verdict = "OK" if s.get("ok") else f"FAILED: {s.get('failure')}"
    print(f"companion demo: transfer {verdict}")
