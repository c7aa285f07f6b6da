"""What a fuzz run must show (pure): setpoints valid and on the plan, the stream's rate, memory bounded.

Nothing here reads the service: the setpoints are the ones the simulator's side of the relay delivered
(decoded from the wire), the limits are the configured ones, the plans are the schedules the service had.
"""

from __future__ import annotations

import itertools
import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from companion.dynamics import VehicleLimits

__all__ = [
    "DeliveredSetpoint",
    "interval_stats_ms",
    "memory_bounded",
    "off_plan_m",
    "rate_kept",
    "setpoint_problem",
]

#: A setpoint is on the plan when some schedule the service had puts the vehicle within this distance of it
#: at a moment within :data:`PLAN_TIME_WINDOW_S` of its delivery (the link-delay lead), m.
PLAN_TOLERANCE_M = 0.5
PLAN_TIME_WINDOW_S = 0.25
PLAN_TIME_STEP_S = 0.005
#: float32 on the wire: relative rounding allowed against a limit
F32_REL = 1e-6


@dataclass(frozen=True, slots=True)
class DeliveredSetpoint:
    """A SET_POSITION_TARGET_LOCAL_NED as delivered to the simulator: ``t_s`` the service clock then, local NED."""

    t_s: float
    position_ned_m: tuple[float, float, float]
    velocity_ned_mps: tuple[float, float, float]
    accel_ned_mps2: tuple[float, float, float]


def setpoint_problem(sp: DeliveredSetpoint, limits: VehicleLimits) -> str | None:
    """Why ``sp`` is not a valid setpoint for a vehicle with ``limits`` (non-finite, too fast, too hard), or None.

    Speed: horizontal speed <= ``v_max_mps``. Acceleration: the horizontal acceleration's magnitude within the
    body-frame box's corner, ``hypot(max |a_x|, max |a_y|)`` (the box in any heading).
    """
    values = (*sp.position_ned_m, *sp.velocity_ned_mps, *sp.accel_ned_mps2)
    if not all(math.isfinite(v) for v in values):
        return f"non-finite setpoint {values}"
    speed = math.hypot(sp.velocity_ned_mps[0], sp.velocity_ned_mps[1])
    if speed > limits.v_max_mps * (1 + F32_REL) + 1e-9:
        return f"speed {speed:.4f} m/s over v_max {limits.v_max_mps:g}"
    ax = max(abs(a) for a in limits.accel_body_x_mps2)
    ay = max(abs(a) for a in limits.accel_body_y_mps2)
    accel = math.hypot(sp.accel_ned_mps2[0], sp.accel_ned_mps2[1])
    if accel > math.hypot(ax, ay) * (1 + F32_REL) + 1e-9:
        return f"acceleration {accel:.4f} m/s^2 over the body box's {math.hypot(ax, ay):.4f}"
    return None


def off_plan_m(sp: DeliveredSetpoint, schedules: Sequence[Any]) -> float:
    """How far ``sp`` is from every schedule (``setpoint_at(t)``) within the time window, m (inf if none)."""
    best = math.inf
    n = round(PLAN_TIME_WINDOW_S / PLAN_TIME_STEP_S)
    x, y, z = sp.position_ned_m
    for sched in schedules:
        if sched.empty:
            continue
        for i in range(-n, n + 1):
            t = sp.t_s + i * PLAN_TIME_STEP_S
            if t < sched.starts_s[0]:
                continue
            p = sched.setpoint_at(t).position_ned_m
            best = min(best, math.dist((x, y, z), p))
            if best < PLAN_TOLERANCE_M / 10:
                return best
    return best


def interval_stats_ms(times_s: Sequence[float]) -> dict[str, float | None]:
    """``n``, p50 / p99 / max of successive intervals, ms (None without two times)."""
    d = [1000.0 * (b - a) for a, b in itertools.pairwise(times_s)]
    if not d:
        return {"n": 0.0, "p50_ms": None, "p99_ms": None, "max_ms": None}
    d.sort()
    return {
        "n": float(len(d)),
        "p50_ms": round(statistics.median(d), 3),
        "p99_ms": round(d[min(len(d) - 1, math.ceil(0.99 * len(d)) - 1)], 3),
        "max_ms": round(d[-1], 3),
    }


def rate_kept(baseline: dict[str, float | None], fuzz: dict[str, float | None], *, period_ms: float) -> bool:
    """The fuzz window's p99 within 1 ms of the baseline's, and no interval longer than the baseline's longest
    or 1.5 periods (no setpoint missed)."""
    b99, bmax, f99, fmax = baseline["p99_ms"], baseline["max_ms"], fuzz["p99_ms"], fuzz["max_ms"]
    if b99 is None or bmax is None or f99 is None or fmax is None:
        return False
    return f99 <= b99 + 1.0 and fmax <= max(bmax, 1.5 * period_ms)


def memory_bounded(rss_kib: Sequence[int], *, rel: float = 0.10, abs_kib: int = 4096) -> bool:
    """True if the last third's peak is within ``rel`` (+ ``abs_kib``) of the first third's peak."""
    if len(rss_kib) < 3:
        return True
    k = max(1, len(rss_kib) // 3)
    return max(rss_kib[-k:]) <= max(rss_kib[:k]) * (1 + rel) + abs_kib
