"""A moving multicopter's join onto a circle it is already near: the plan when the shooting solve finds none.

Frame: local NED, horizontal plane. Pure functions.

**Why.** A copter following a moving target replans every few seconds from on or near the previous circle,
moving almost along the new one (``docs/reliability.md``, the long soak). With ``r_min = 0`` the distance cost
has no optimum a plan can reach there: the shortest paths brake towards the speed floor to turn on the spot,
and SLSQP, started even from a *feasible* join (measured: a start 0.41 m outside the circle at 5 m/s, 11 deg
into it; every final time from 0.5 to 12 s), walks into near-zero speeds where the curvature rows blow up and
ends infeasible ("the shooting solve found no feasible final time"). The transfer is easy to fly, so when the
solve finds nothing this module builds it directly instead.

**The join.** In polar coordinates about the circle's centre, the radial offset ``x = |p - c| - R`` follows the
cubic from ``(x0, x0')`` to ``(0, 0)`` over ``T`` (it overshoots and comes back when the start moves into the
circle faster than it can brake: an S-turn), while the speed along the circle goes linearly from the start's to
the arrival speed (at most 90 % of ``sqrt(a_lat R)`` and of ``v_max``). ``T`` is the shortest (from 2 s, in
steps of x1.25) whose radial acceleration plus the orbit's centripetal one stays within half the lateral box.
The zero-order-hold controls are the least-squares fit to the cubic (:func:`companion.planner._warmstart.
fit_controls`) plus the least-norm correction that puts the last sample exactly on the circle, tangent to it
(the final state is linear in the controls). The plan is then held to the independent check like any other
(:func:`companion.planner.check.check_samples`); if it fails, ``T`` is lengthened (x1.5, at most
:data:`_JOIN_TRIES` times) and otherwise there is no plan. Every decision is by counts, never by wall time.
"""

from __future__ import annotations

import math
import time
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from companion.dynamics import HOVER_SPEED_MPS
from companion.planner._hover import distance_to_circle_m, hover_bound_note
from companion.planner._search import path_length_m, speed_squared_integral
from companion.planner._types import CostKind, Direction, Plan, PlanSamples, Scenario
from companion.planner._warmstart import fit_controls
from companion.planner.check import check_samples

FloatArray = NDArray[np.float64]

__all__ = ["direct_plan", "join_plan", "join_samples"]

_STEP_S = 0.5  #: the join's zero-order-hold step, s (at most; the checks allow 2 s)
_T_MIN_S = 2.0  #: the shortest join, s
_T_MAX_S = 120.0  #: the longest join tried, s
_LAT_SHARE = 0.6  #: share of the lateral box the join's radial plus centripetal acceleration may use
_JOIN_TRIES = 4  #: lengthenings of T (x1.5) after a join fails the check


def _duration_s(x0_m: float, u0_mps: float, centripetal_mps2: float, accel_mps2: float) -> float | None:
    """Shortest ``T`` (from :data:`_T_MIN_S`, x1.25 steps) whose cubic's peak radial acceleration plus
    ``centripetal_mps2`` is within ``accel_mps2``; None if none up to :data:`_T_MAX_S`."""
    t = _T_MIN_S
    while t <= _T_MAX_S:
        # the cubic's acceleration is linear in time: its extremes are at the ends
        peak = max(abs(-6.0 * x0_m - 4.0 * u0_mps * t), abs(6.0 * x0_m + 2.0 * u0_mps * t)) / t**2
        if peak + centripetal_mps2 <= accel_mps2:
            return t
        t *= 1.25
    return None


def _reference(
    scenario: Scenario, direction: Direction, t_f_s: float, n: int, w_end_mps: float
) -> tuple[FloatArray, FloatArray]:
    """Positions and velocities (n+1, 2), NED, of the polar join at ``n + 1`` evenly spaced times."""
    s0, c = scenario.start, scenario.circle
    sgn = 1.0 if direction == "cw" else -1.0  # cw: the bearing from the centre grows (north -> east)
    r = s0.position_ne - c.centre_ne
    d = float(np.hypot(*r))
    rh = r / d
    th = sgn * np.array([-rh[1], rh[0]])
    x0, u0, w0 = d - c.radius_m, float(s0.velocity_ne @ rh), float(s0.velocity_ne @ th)
    fine = 20 * n
    tau = np.linspace(0.0, 1.0, fine + 1)
    # cubic Hermite from (x0, u0 T) to (0, 0): x(tau) and dx/dt
    x = x0 * (2 * tau**3 - 3 * tau**2 + 1) + u0 * t_f_s * (tau**3 - 2 * tau**2 + tau)
    xd = (x0 * (6 * tau**2 - 6 * tau) + u0 * t_f_s * (3 * tau**2 - 4 * tau + 1)) / t_f_s
    w = w0 + (w_end_mps - w0) * tau
    rad = c.radius_m + x
    rate = sgn * w / rad
    theta0 = math.atan2(rh[1], rh[0])
    theta = theta0 + np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(tau) * t_f_s)])
    u = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    tv = sgn * np.stack([-u[:, 1], u[:, 0]], axis=1)
    pos = c.centre_ne + rad[:, None] * u
    vel = xd[:, None] * u + w[:, None] * tv
    return pos[::20], vel[::20]


def join_samples(scenario: Scenario, direction: Direction) -> PlanSamples | None:
    """The join onto the circle in ``direction`` (module docstring), or None: not a moving hover start moving
    along ``direction``, or no join passes the check."""
    lim, s0, c = scenario.limits, scenario.start, scenario.circle
    if not lim.can_hover or s0.speed_mps < HOVER_SPEED_MPS:
        return None
    r = s0.position_ne - c.centre_ne
    d = float(np.hypot(*r))
    if d <= 0.0:
        return None
    rh = r / d
    sgn = 1.0 if direction == "cw" else -1.0
    w0 = float(s0.velocity_ne @ (sgn * np.array([-rh[1], rh[0]])))
    if w0 < 2.0 * HOVER_SPEED_MPS:
        return None  # not moving along the circle that way: a turn-round, the shooting solve's business
    ay_lo, ay_hi = lim.accel_body_y_mps2
    a_lat = min(ay_hi, -ay_lo)
    # the orbit turns right (body +y) cw: its centripetal acceleration uses that side of the box
    a_orbit = ay_hi if direction == "cw" else -ay_lo
    w_end = min(w0, 0.9 * math.sqrt(a_orbit * c.radius_m), 0.9 * lim.v_max_mps)
    t_f = _duration_s(d - c.radius_m, float(s0.velocity_ne @ rh), max(w0, w_end) ** 2 / c.radius_m, _LAT_SHARE * a_lat)
    if t_f is None:
        return None
    for _ in range(_JOIN_TRIES + 1):
        samples = _samples(scenario, direction, t_f, w_end)
        if not check_samples(samples, scenario):
            return samples
        t_f *= 1.5
    return None


def _samples(scenario: Scenario, direction: Direction, t_f_s: float, w_end_mps: float) -> PlanSamples:
    s0, c = scenario.start, scenario.circle
    n = max(4, math.ceil(t_f_s / _STEP_S))
    h = t_f_s / n
    pos, vel = _reference(scenario, direction, t_f_s, n, w_end_mps)
    p0, v0 = s0.position_ne, s0.velocity_ne
    a = fit_controls(p0, v0, pos, vel, t_f_s)
    # the final state is linear in the controls: p_N = p0 + N h v0 + h^2 sum (N - j - 1/2) a_j, v_N = v0 + h sum a_j;
    # the least-norm correction that makes it the reference's end (on the circle, tangent), per axis
    j = np.arange(n)
    m = np.stack([h * h * (n - j - 0.5), np.full(n, h)])  # (2, n)
    p_n = p0 + n * h * v0 + m[0] @ a
    v_n = v0 + m[1] @ a
    resid = np.stack([pos[-1] - p_n, vel[-1] - v_n])  # (2 rows: p, v) x (2 axes)
    a = a + m.T @ np.linalg.solve(m @ m.T, resid)
    v = np.vstack([v0, v0 + h * np.cumsum(a, axis=0)])
    p = np.vstack([p0, p0 + np.cumsum(v[:-1] * h + 0.5 * h * h * a, axis=0)])
    r1 = p[-1] - c.centre_ne
    a_last = -r1 / float(np.hypot(*r1)) * float(v[-1] @ v[-1]) / c.radius_m
    t = np.linspace(0.0, t_f_s, n + 1)
    return PlanSamples.from_arrays(t, p, v, np.vstack([a, a_last]))


def direct_plan(
    scenario: Scenario,
    samples: PlanSamples,
    direction: Direction,
    cost: CostKind,
    status: Literal["optimal", "feasible"],
    message: str,
    *,
    why: str,
    t0: float,
) -> Plan:
    """The plan of a hover vehicle's ``samples`` built without the shooting solve (a join, or one step on the
    circle), its cost, the distance-to-circle bound and its note; ``t0`` as in :func:`join_plan`."""
    length = path_length_m(samples)
    duration = float(samples.t_s[-1])
    value = {"distance": length, "time": duration, "speed": speed_squared_integral(samples)}[cost]
    bound = distance_to_circle_m(scenario)
    return Plan(
        id=scenario.id,
        status=status,
        cost_kind=cost,
        cost=value,
        length_m=length,
        duration_s=duration,
        lower_bound_m=bound,
        gap=length / bound - 1.0 if bound > 0 else 0.0,
        arrival_direction=direction,
        solve_time_ms=(time.perf_counter() - t0) * 1e3,
        message=message + hover_bound_note(scenario, tight=status == "optimal") + (f"; {why}" if why else ""),
        samples=samples,
        planner="shooting",
    )


def join_plan(scenario: Scenario, directions: list[Direction], cost: CostKind, why: str, t0: float) -> Plan | None:
    """The plan of the first of ``directions`` a join reaches (:func:`join_samples`), or None.

    ``t0``: when the plan was asked for (``time.perf_counter()``), for its solve time. Its status is
    ``feasible``: it passed the check, but no optimiser stands behind it."""
    for direction in directions:
        samples = join_samples(scenario, direction)
        if samples is None:
            continue
        duration = float(samples.t_s[-1])
        message = (
            f"{cost} plan: the shooting solve found no feasible final time from this start near the circle, so "
            f"the vehicle joins it along a smooth {duration:.1f} s curve"
        )
        return direct_plan(scenario, samples, direction, cost, "feasible", message, why=why, t0=t0)
    return None
