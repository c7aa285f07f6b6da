"""Sweep of follow-target starts for a copter (v_min 0): a start a few metres outside the circle, moving nearly
along it, the case the 30-minute soak found infeasible with ``r_min_m = 0`` (docs/reliability.md).

Prints one line per start and the infeasible count, solve time p50/p95 and the plans' flight time against
``length / v_max`` (a plan that crawls has a ratio far above 1). Run it from the worktree::

    .venv/bin/python tools/copter_follow_sweep.py [--r-min 0] [--cost distance] [--family follow|near|all]

Frame: local NED; the circle is centred at the origin, radius 50 m; the soak's limits (v_max 8 m/s, a 2 m/s^2
body box). The 48 starts: 2, 5, 10, 15 m outside x 1, 3, 5 m/s x four headings (along the circle in either
sense, and 15 deg into or out of it), at bearings spread by the golden angle.

Measured 2026-12-16 (load average 14, 2 cores shared), distance cost, r_min 0: before the solve held a radius
of its own (:func:`companion.planner._hover.solver_turn_radius_m`) 36 of 48 infeasible, solve p50 1.9 s p95
3.1 s, the 12 planned at T/(L/v_max) 10-15 (crawling); after, 0 of 48, p50 0.09 s p95 0.37 s, T/(L/v_max) p50
2.7, max 8.8 (the 1 m/s starts fly at about their start speed: the distance cost does not reward speed).

The "near" family (``--family near``, 144 starts; the long soak's later failing replans were 0.06-0.41 m from the
circle at 5 m/s, 11-12 deg off the tangent): 0.1, 0.3, 0.6, 1, 2 and 5 m inside or outside x 3, 5 m/s x heading
errors of 5, 11 and 20 deg into or out of the circle, the sense alternating. Measured 2026-12-16 08:55-09:00 UTC
(load average 14-16, two sweeps at once), distance cost, r_min 0: before the join
(:mod:`companion.planner._hover_join`) 19 of 144 infeasible ("the shooting solve found no feasible final time",
all at 5 m/s, 0.1-1 m from the circle), solve p50 0.64 s p95 6.2 s max 34 s; after, ``--family all``: 0 of 192
(the 19 planned by the join, T/(L/v_max) 1.6-1.7: at their start speed), solve p50 0.28 s p95 3.2 s max 7.1 s
wall; the 48 "follow" starts unchanged (0 of 48).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from companion.dynamics import VehicleLimits
from companion.planner import Scenario, StartState, TargetCircle, plan_transfer
from companion.planner.check import check_samples

RADIUS_M = 50.0
OUTSIDE_M = (2.0, 5.0, 10.0, 15.0)
SPEEDS_MPS = (1.0, 3.0, 5.0)
#: (sense along the circle: +1 cw, -1 ccw as seen from above; heading offset from the tangent, rad, + = outward)
HEADINGS = ((1.0, 0.0), (-1.0, 0.0), (1.0, math.radians(-15.0)), (-1.0, math.radians(15.0)))
#: the "near" family (the long soak's failing replans: 0.06-0.41 m from the circle, 5 m/s, 11-12 deg off the
#: tangent): offsets from the circle (m, + outside), speeds and heading errors (+ = outward), both senses
NEAR_OFFSETS_M = (-5.0, -2.0, -1.0, -0.6, -0.3, -0.1, 0.1, 0.3, 0.6, 1.0, 2.0, 5.0)
NEAR_SPEEDS_MPS = (3.0, 5.0)
NEAR_HEADINGS_RAD = tuple(math.radians(x) for x in (-20.0, -11.0, -5.0, 5.0, 11.0, 20.0))


def limits(r_min_m: float) -> VehicleLimits:
    """The soak's copter limits with the given ``r_min_m``."""
    return VehicleLimits(
        v_min_mps=0.0, v_max_mps=8.0, accel_body_x_mps2=(-2.0, 2.0), accel_body_y_mps2=(-2.0, 2.0), r_min_m=r_min_m
    )


def follow_start(outside_m: float, speed_mps: float, sense: float, offset_rad: float, bearing_rad: float) -> StartState:
    """A start ``outside_m`` outside the circle at ``bearing_rad`` (from north, NED), moving at ``speed_mps``
    along the tangent of sense ``sense`` (+1 cw) turned ``offset_rad`` outward."""
    d = RADIUS_M + outside_m
    radial = np.array([math.cos(bearing_rad), math.sin(bearing_rad)])
    tangent = sense * np.array([-radial[1], radial[0]])  # cw in NED: north -> east
    v = speed_mps * (math.cos(offset_rad) * tangent + math.sin(offset_rad) * radial)
    return StartState(north_m=d * radial[0], east_m=d * radial[1], v_north_mps=float(v[0]), v_east_mps=float(v[1]))


def near_scenarios(r_min_m: float, cost: str = "distance") -> list[Scenario]:
    """The 144 "near" scenarios: on or near the circle, moving nearly along it (the sense alternates)."""
    out = []
    golden = math.pi * (3.0 - math.sqrt(5.0))
    k = 0
    for outside in NEAR_OFFSETS_M:
        for speed in NEAR_SPEEDS_MPS:
            for offset in NEAR_HEADINGS_RAD:
                sense = 1.0 if k % 2 == 0 else -1.0
                bearing = (k * golden) % (2 * math.pi) - math.pi
                out.append(
                    Scenario(
                        id=f"near-{outside:+g}m-{speed:g}mps-{'cw' if sense > 0 else 'ccw'}{math.degrees(offset):+.0f}",
                        start=follow_start(outside, speed, sense, offset, bearing),
                        circle=TargetCircle(north_m=0.0, east_m=0.0, radius_m=RADIUS_M, direction="either"),
                        limits=limits(r_min_m),
                        cost=cost,  # type: ignore[arg-type]
                    )
                )
                k += 1
    return out


def sweep_scenarios(r_min_m: float, cost: str = "distance") -> list[Scenario]:
    """The 48 follow-target scenarios."""
    out = []
    golden = math.pi * (3.0 - math.sqrt(5.0))
    k = 0
    for outside in OUTSIDE_M:
        for speed in SPEEDS_MPS:
            for sense, offset in HEADINGS:
                bearing = (k * golden) % (2 * math.pi) - math.pi
                out.append(
                    Scenario(
                        id=f"follow-{outside:g}m-{speed:g}mps-{'cw' if sense > 0 else 'ccw'}{math.degrees(offset):+.0f}",
                        start=follow_start(outside, speed, sense, offset, bearing),
                        circle=TargetCircle(north_m=0.0, east_m=0.0, radius_m=RADIUS_M, direction="either"),
                        limits=limits(r_min_m),
                        cost=cost,  # type: ignore[arg-type]
                    )
                )
                k += 1
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--r-min", type=float, default=0.0)
    ap.add_argument("--cost", default="distance")
    ap.add_argument("--only", type=int, nargs="*", help="indices of the starts to plan")
    ap.add_argument("--family", choices=("follow", "near", "all"), default="all", help="which starts (default all)")
    args = ap.parse_args()
    scs = (sweep_scenarios(args.r_min, args.cost) if args.family != "near" else []) + (
        near_scenarios(args.r_min, args.cost) if args.family != "follow" else []
    )
    idx = args.only if args.only else range(len(scs))
    bad, joined, times, ratios = [], [], [], []
    for i in idx:
        sc = scs[i]
        t0 = time.perf_counter()
        p = plan_transfer(sc)
        dt = time.perf_counter() - t0
        times.append(dt)
        problems = check_samples(p.samples, sc) if p.samples is not None else ["no samples"]
        ok = p.ok and not problems
        line = f"{i:2d} {sc.id:28s} {p.status:10s} {dt:6.2f}s"
        if p.ok and p.length_m is not None and p.duration_s is not None:
            ratio = p.duration_s / (p.length_m / sc.limits.v_max_mps)
            ratios.append(ratio)
            line += f" L {p.length_m:6.1f} m T {p.duration_s:5.1f} s T/(L/vmax) {ratio:4.1f}"
        if p.ok and "joins it" in p.message:
            joined.append(i)
            line += "  (join)"
        if not ok:
            bad.append(i)
            line += f"  FAIL {p.message[:80] if not p.ok else problems[:1]}"
        print(line, flush=True)
    t = np.array(times)
    print(
        f"r_min {args.r_min:g} cost {args.cost} {args.family}: {len(bad)} of {len(t)} not planned/feasible {bad}; "
        f"{len(joined)} planned by the join (companion.planner._hover_join); "
        f"solve p50 {np.percentile(t, 50):.2f} s p95 {np.percentile(t, 95):.2f} s max {t.max():.2f} s"
    )
    if ratios:
        r = np.array(ratios)
        print(
            f"flight time / (length / v_max): p50 {np.median(r):.1f} p95 {np.percentile(r, 95):.1f} max {r.max():.1f}"
        )


if __name__ == "__main__":
    main()
