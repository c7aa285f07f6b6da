"""Planning for a vehicle that can hover (``limits.v_min_mps == 0``, a multicopter): warm start and lower bound.

Frame: local NED, horizontal plane. Pure functions.

**The lower bound degenerates.** A fixed-wing's bound is the shortest path that never turns tighter than
``max(r_min, v_min^2 / a_lat)``. A vehicle with no minimum speed can slow down until its lateral box turns it as
tightly as it likes (``v^2 / a_lat -> 0``), stop, and turn on the spot; even with ``r_min`` configured it can stop
and fly back the way it came (a cusp, which the curvature of a zero-order-hold step, ``|v x a| / |v|^3``, does not
see: velocity and acceleration are parallel through the stop). No curvature bound is left that every feasible
path keeps, so the bound that remains valid is the distance to the nearest tangent pose: any pose on the circle
can be made tangent by turning on the spot, and every path to the circle is at least as long as the straight
line to its nearest point,

    L >= | |p0 - c| - R |.

It is not a loose formality: for ``r_min = 0`` it is the infimum of the feasible lengths (fly straight to the
nearest point, stop there, turn on the spot, leave along the circle). The planner keeps the moving vehicle above
:data:`companion.dynamics.HOVER_SPEED_MPS` and turns it at speeds it can fly, so its plans sit above this bound
and are not called certified; the plan's message says that the bound degenerates and why.

**The warm start.** From rest the vehicle has no heading, so the warm-start path leaves in the heading whose
analytic path (turning at :func:`warm_turn_radius_m`) is shortest; moving, it leaves along its velocity. A drift
below the hover speed with ``r_min`` configured leaves along or against the drift, whichever is shorter (the
first step's curvature is held above the hover speed, see :mod:`companion.planner._inner`).
"""

from __future__ import annotations

import math

import numpy as np

from companion.dynamics import HOVER_SPEED_MPS, VehicleLimits
from companion.planner._types import Direction, PlanSamples, Scenario
from companion.planner.dubins import shortest_path_to_circle

__all__ = [
    "ON_CIRCLE_M",
    "distance_to_circle_m",
    "hover_bound_note",
    "on_circle_samples",
    "solver_turn_radius_m",
    "warm_heading_rad",
    "warm_turn_radius_m",
]

_REST_HEADINGS = 16  #: headings tried for the warm start from rest


def warm_turn_radius_m(lim: VehicleLimits, circle_radius_m: float) -> float:
    """Turn radius of the warm-start path, m: the fixed-wing bound radius, or for a vehicle that can hover the
    radius its lateral box allows at half the speed it may hold on the circle, at least ``r_min`` and at least
    ``4 a_lat (1 s)^2`` (a turn at speed v takes ``v / a_lat`` s per radian, and a zero-order-hold grid of
    steps of a second or more must be able to follow it: from v = 2 a_lat x 1 s up)."""
    if not lim.can_hover:
        return lim.bound_turn_radius_m
    v_warm = 0.5 * min(lim.v_max_mps, math.sqrt(lim.accel_lat_max_mps2 * circle_radius_m))
    return max(lim.r_min_m, v_warm**2 / lim.accel_lat_max_mps2, 4.0 * lim.accel_lat_max_mps2 * 1.0**2)


def solver_turn_radius_m(lim: VehicleLimits, circle_radius_m: float, start_speed_mps: float) -> float:
    """Turn radius the shooting solve holds once the vehicle moves, m: ``r_min``, or for a vehicle that can hover,
    with ``r_min`` 0 and moving at the start (at least the hover speed), the warm-start radius
    (:func:`warm_turn_radius_m`), at most half the circle's radius.

    With ``r_min = 0`` the distance cost has no optimum a plan can reach: the shortest paths slow down towards
    the speed floor to turn ever tighter, and SLSQP, pulled towards "fly straight to the circle, stop, turn on the
    spot" (which the floor and the tangency forbid), ends infeasible. A start a few metres outside the circle
    moving nearly along it (a copter following a target) failed 36 of 48 such starts so (the sweep in
    ``tools/copter_follow_sweep.py``), and the plans that succeeded crawled at the start speed. Holding a radius
    the vehicle turns at half its orbit speed makes the problem well posed (the fixed-wing's, with no speed
    floor to brake to); it only widens turns the plan would have flown at walking pace. From rest the plan
    needs no such radius (it flies straight at the circle and slows down to turn there, within 1 % of the
    bound, ``tests/test_planner_hover.py``), so it keeps ``r_min``. Fixed-wings: ``r_min``.
    """
    if not lim.can_hover or lim.r_min_m > 0.0 or start_speed_mps < HOVER_SPEED_MPS:
        return lim.r_min_m
    return min(warm_turn_radius_m(lim, circle_radius_m), 0.5 * circle_radius_m)


def distance_to_circle_m(scenario: Scenario) -> float:
    """``| |p0 - c| - R |``, m: the lower bound of a vehicle that can hover (module docstring)."""
    s, c = scenario.start, scenario.circle
    return abs(math.hypot(s.north_m - c.north_m, s.east_m - c.east_m) - c.radius_m)


def hover_bound_note(scenario: Scenario, *, tight: bool) -> str:
    """What the plan's message says about the degenerate bound (``tight``: the plan is certified against it)."""
    note = (
        f" (v_min 0: the vehicle can stop and turn on the spot, so the lower bound degenerates to the distance to "
        f"the circle, {distance_to_circle_m(scenario):.1f} m"
    )
    if tight:
        return note + ", and the plan nearly does that: it slows down to turn where it meets the circle)"
    return note + "; the plan turns at speeds it can fly, so the bound is not tight here)"


def warm_heading_rad(scenario: Scenario, directions: list[Direction], turn_radius_m: float) -> float:
    """Heading the warm-start path leaves in, rad from north towards east (NED)."""
    s0 = scenario.start
    if s0.speed_mps >= HOVER_SPEED_MPS or not scenario.limits.can_hover:
        return s0.heading_rad
    c = scenario.circle
    asked = directions[0] if len(directions) == 1 else "either"
    headings = list(np.linspace(0.0, 2.0 * math.pi, _REST_HEADINGS, endpoint=False))
    if scenario.limits.r_min_m > 0.0 and s0.speed_mps > 0.0:
        # drifting with r_min configured: the first step must accelerate along or against the drift (its
        # curvature |v0 x a| / |v|^3 is held where it passes the hover speed), so the path leaves that way
        headings = [s0.heading_rad, s0.heading_rad + math.pi]
    best = (math.inf, 0.0)
    for heading in headings:
        db = shortest_path_to_circle(
            s0.position_ne, float(heading), c.centre_ne, c.radius_m, asked, turn_radius_m, n_sweep=180
        )
        best = min(best, (db.length_m, float(heading)))
    return best[1]


#: a hover start this close to the circle (m) is on it: its plan is one step along the circle (:func:`on_circle_samples`)
ON_CIRCLE_M = 0.01


def on_circle_samples(scenario: Scenario, direction: Direction, *, tangent_tol_rad: float) -> PlanSamples | None:
    """For a hover start on the circle: one step of constant acceleration along the tangent, or None.

    Already on the circle, the vehicle only has to get moving along it: one step of ``h`` s to half the hover
    acceleration times ``h`` along the tangent (taking out any drift), which moves it about ``a_h h^2 / 4`` along
    the tangent, whose direction then differs from the circle's by that over ``R``; ``h`` keeps this at a fifth of
    ``tangent_tol_rad``. The last sample's acceleration is the centripetal one that holds the circle. (The shooting solve's distance cost has no well-posed optimum here: every slow
    crawl along the circle is nearly as short, and SLSQP wanders among them.)
    """
    lim, s0, c = scenario.limits, scenario.start, scenario.circle
    if not lim.can_hover or s0.speed_mps >= HOVER_SPEED_MPS:
        return None
    r = np.array([s0.north_m - c.north_m, s0.east_m - c.east_m])
    d = float(np.hypot(*r))
    if abs(d - c.radius_m) > ON_CIRCLE_M or d <= 0.0:
        return None
    tangent = np.array([-r[1], r[0]]) / d * (1.0 if direction == "cw" else -1.0)  # cw: r x t > 0 (NED)
    a_h = lim.hover_accel_mps2
    # end at speed a_h h / 2 along the tangent: the vehicle goes about a_h h^2 / 4 along it
    h = min(2.0, math.sqrt(0.2 * tangent_tol_rad * c.radius_m / (0.25 * a_h)))
    v0 = s0.velocity_ne
    v1 = 0.5 * a_h * h * tangent
    a = (v1 - v0) / h  # a drift is taken out in the same step
    if float(np.hypot(*a)) > a_h:
        return None  # drifting too fast for that: the shooting solve plans it
    p1 = s0.position_ne + 0.5 * h * (v0 + v1)
    r1 = p1 - c.centre_ne
    a_last = -r1 / float(np.hypot(*r1)) * float(v1 @ v1) / c.radius_m
    return PlanSamples.from_arrays(
        np.array([0.0, h]), np.stack([s0.position_ne, p1]), np.stack([v0, v1]), np.stack([a, a_last])
    )
