"""A fast stand-in planner: the analytic shortest path to the circle, flown at constant speed (pure).

``plan_dubins(scenario) -> Plan`` has the same signature and result type as
:func:`companion.planner.plan_transfer`, runs in milliseconds, and is feasible for the limits by construction
(curvature ``<= 1 / turn_radius``, constant speed clamped into ``[v_min, v_max]``). The service's tests and
benchmark use it where the point is the service, not the optimiser; flights use the real planner.
"""

from __future__ import annotations

import math
import time

import numpy as np

from companion.planner import Direction, Plan, PlanSamples, Scenario
from companion.planner.dubins import shortest_path_to_circle

__all__ = ["plan_dubins", "plan_slow_dubins"]

DEFAULT_DT_S = 0.5


def plan_dubins(scenario: Scenario, *, dt_s: float = DEFAULT_DT_S) -> Plan:
    t0 = time.perf_counter()
    lim = scenario.limits
    s0 = scenario.start
    speed = min(max(s0.speed_mps, lim.v_min_mps, 1.0), lim.v_max_mps)
    heading = s0.heading_rad
    c = scenario.circle
    dirs: tuple[Direction, ...] = ("cw", "ccw") if c.direction == "either" else (c.direction,)
    best = min((shortest_path_to_circle(s0.position_ne, heading, c.centre_ne, c.radius_m, d, lim.turn_radius_m)
                for d in dirs), key=lambda d: d.length_m)
    length = best.length_m
    n = max(math.ceil(length / speed / dt_s), 1)
    t = np.linspace(0.0, length / speed, n + 1)
    pos, hdg, _ = best.path.sample(t * speed)
    v = speed * np.stack([np.cos(hdg), np.sin(hdg)], axis=-1)
    # control k held over [t_k, t_k+1): the exact velocity change, so the zero-order hold reproduces the samples
    right = np.stack([-np.sin(hdg), np.cos(hdg)], axis=-1)  # to the right of the velocity (cw side)
    a = np.empty_like(v)
    a[:-1] = np.diff(v, axis=0) / (t[1] - t[0])
    pos[1:] = pos[0] + np.cumsum(v[:-1] * (t[1] - t[0]) + 0.5 * a[:-1] * (t[1] - t[0]) ** 2, axis=0)
    sign = 1.0 if best.arrival_direction == "cw" else -1.0
    a[-1] = sign * speed * speed / c.radius_m * right[-1]
    samples = PlanSamples(t_s=t, north_m=pos[:, 0], east_m=pos[:, 1], v_north_mps=v[:, 0], v_east_mps=v[:, 1],
                          a_north_mps2=a[:, 0], a_east_mps2=a[:, 1])
    return Plan(id=scenario.id, status="feasible", cost_kind="distance", cost=length, length_m=length,
                duration_s=float(t[-1]), lower_bound_m=length, gap=0.0, arrival_direction=best.arrival_direction,
                solve_time_ms=1000.0 * (time.perf_counter() - t0), message="analytic Dubins path (stand-in)",
                samples=samples, planner="dubins")


def plan_slow_dubins(scenario: Scenario) -> Plan:
    """:func:`plan_dubins` after burning about 1.5 s of CPU: a planner-sized load for the benchmark."""
    t0 = time.perf_counter()
    x = 0.0
    while time.perf_counter() - t0 < 1.5:
        x += sum(math.sin(i) for i in range(1000))
    return plan_dubins(scenario)
