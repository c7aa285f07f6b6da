"""A plan shorter than the length bound is compared with the bound for the limits it holds (issue 15).

The planner keeps the limits exactly at the samples and within a fraction of a per cent between them. Found by a
random draw of ``test_planner.py``'s property test: a start inside a circle whose shortest path is a right turn
then a left turn, both at ``r_min``, with the two turn circles almost touching. At 245 m they overlap, so no path
that keeps the limits everywhere is shorter than 926 m; 0.3 % tighter, a right-left path exists and is 856 m.
The plan flew the 898 m path and was reported "certified within -2.96 %", a bound it had beaten.
"""

from __future__ import annotations

import itertools
import math

from companion.dynamics import VehicleLimits
from companion.planner import Scenario, StartState, TargetCircle, plan_transfer
from companion.planner._bound import held_limits_bound_m, lower_bound_m
from companion.planner.check import between_excess

LIMITS = VehicleLimits(
    v_min_mps=10.0, v_max_mps=20.0, accel_body_x_mps2=(-2.0, 2.0), accel_body_y_mps2=(-2.0, 2.0), r_min_m=245.0
)
TOUCHING = Scenario(
    start=StartState(north_m=0.0, east_m=0.0, v_north_mps=9.305, v_east_mps=5.866),
    circle=TargetCircle(north_m=252.656, east_m=0.0, radius_m=298.594, direction="ccw"),
    limits=LIMITS,
)


def _right_left_length_m(r_m: float) -> float | None:
    """The right-then-left path of radius ``r_m`` from TOUCHING's start onto its circle, by hand: the right circle
    is fixed by the start; the left circle's centre is 2 r from it and r inside the target circle (radius R), so
    that the left arc ends tangent to the target circle (internally, turning the same way round). None where no
    such path exists."""
    s = TOUCHING.start
    heading = math.atan2(s.v_east_mps, s.v_north_mps)
    # NED: right of the heading is heading + 90 deg
    cr = (s.north_m + r_m * math.cos(heading + math.pi / 2), s.east_m + r_m * math.sin(heading + math.pi / 2))
    c = TOUCHING.circle
    big_r = c.radius_m - r_m  # left centre to target centre
    d = math.dist(cr, (c.north_m, c.east_m))
    if not abs(2 * r_m - big_r) <= d <= 2 * r_m + big_r:
        return None
    # the two intersections of |x - cr| = 2r and |x - c| = R - r
    a = (4 * r_m**2 - big_r**2 + d**2) / (2 * d)
    h = math.sqrt(max(0.0, 4 * r_m**2 - a * a))
    ux, uy = (c.north_m - cr[0]) / d, (c.east_m - cr[1]) / d
    best = None
    for sign in (1.0, -1.0):
        cl = (cr[0] + a * ux - sign * h * uy, cr[1] + a * uy + sign * h * ux)
        # right arc: from the start round cr to the point midway to cl (clockwise seen from above: the bearing
        # from the centre grows in NED)
        b0 = math.atan2(s.east_m - cr[1], s.north_m - cr[0])
        b1 = math.atan2(cl[1] - cr[1], cl[0] - cr[0])
        right = (b1 - b0) % (2 * math.pi)
        # left arc: from the joint round cl (bearing falls) to the point on the far side from the target centre
        j0 = math.atan2(cr[1] - cl[1], cr[0] - cl[0])
        j1 = math.atan2(cl[1] - c.east_m, cl[0] - c.north_m)
        left = (j0 - j1) % (2 * math.pi)
        length = r_m * (right + left)
        best = length if best is None else min(best, length)
    return best


def test_the_hand_built_path_shows_the_jump() -> None:
    # at 245 m the right-left path does not exist (the circles overlap); 0.3 % tighter it does, and it is short
    assert _right_left_length_m(245.0) is None
    tight = _right_left_length_m(245.0 / 1.003)
    assert tight is not None and 845.0 < tight < 870.0  # 7-8 % shorter than the bound at 245 m
    assert lower_bound_m(TOUCHING, ["ccw"]) > 920.0  # every path that keeps r_min everywhere is longer


def test_a_plan_below_the_bound_is_compared_with_the_bound_for_the_limits_it_holds() -> None:
    plan = plan_transfer(TOUCHING)
    assert plan.status in ("optimal", "feasible") and plan.samples is not None
    assert plan.length_m is not None and plan.lower_bound_m is not None and plan.gap is not None
    excess = between_excess(plan.samples, TOUCHING)
    assert 0.0 < excess < 0.01
    assert plan.length_m < lower_bound_m(TOUCHING, ["ccw"])  # it did beat the bound for exact limits
    assert plan.lower_bound_m <= plan.length_m  # ... and not the one it is now compared with
    assert plan.gap >= 0.0
    assert "between samples" in plan.message
    assert "certified" not in plan.message or "not certified" in plan.message


def test_the_held_bound_is_the_bound_at_zero_excess_and_falls_with_it() -> None:
    nominal = lower_bound_m(TOUCHING, ["ccw"])
    assert held_limits_bound_m(TOUCHING, ["ccw"], 0.0) == nominal
    values = [held_limits_bound_m(TOUCHING, ["ccw"], e) for e in (0.0, 0.001, 0.003, 0.01)]
    assert all(b <= a + 1e-9 for a, b in itertools.pairwise(values))
    hand = _right_left_length_m(245.0 / 1.003)
    assert hand is not None and values[2] <= hand + 1e-6  # never above a path that keeps those limits
