"""The certified lower bound on the length of every feasible transfer (pure).

Frame: local NED, horizontal plane.

**A vehicle that must keep flying** (``v_min > 0``): every feasible path's curvature is at most
``1 / max(r_min, v_min^2 / max(a_y,lo|, a_y,hi))`` everywhere (the turn radius limit, and the lateral box at a
speed of at least v_min), so it is a curvature-bounded path from the start pose to a pose tangent to the circle in
an arrival direction the vehicle can hold, and it is at least as long as the shortest such path
(:func:`companion.planner.dubins.shortest_path_to_circle`, Manyam et al., arXiv:1804.07238). The bound is tight
when the vehicle can fly that path: a start at v_min with a symmetric lateral box (the thesis' set).

**A start faster than v_min** turns with a curvature of at most ``min(1/r_min, a_y / v^2)`` per side, less than
at v_min, until it has braked (the braking distance ``s_b``). Two proven terms bound what that costs a transfer at
least ``s_b`` long (the compression is computed only where the reachable-set term is not used: on seeds 1 and 3
it was above it in 23 of 528 arrival directions, by less than 0.5 %, and its grid search costs as much again):

- the compression (:mod:`companion.planner._bound_start`): a reparametrisation of any feasible path into a
  curvature-``K_f`` path that is ``W`` metres shorter from a start a little ahead (zero where one side turns at
  its v_min radius from the first metre);
- the reachable set (:mod:`companion.planner._bound_reach`): while it brakes the vehicle's heading stays in an
  interval per arc length, so its position at a split point ``s <= s_b`` lies in a convex set with an exact
  support function; from there on the v_min (per-side) bound holds, so the transfer is at least ``s`` plus the
  least such bound over the final heading and the set (split at ``s_b``; any ``s <= s_b`` would do). It sees a box
  asymmetric only at the start speed, which the compression cannot. Its minimum over the set is sampled (the
  support points in a fan around the direction in which the bound falls fastest, and the final heading on a
  refined grid), checked against denser searches and flown paths; where the rest of the path would be shorter
  than a v_min turn radius (a join close by, where that minimum is irregular) it is not used.

A transfer shorter than ``s_b`` is bounded by the turn radius the speed allows over its length (the short
grid of :func:`companion.planner._bound_start.fast_start_bound_m`). Where the start is at v_min, or the turn
radius limit binds from the start on both sides, both terms are zero and the bound is the one above (the thesis'
set is unchanged).

**A lateral box tighter on one side even at v_min** (``r_L != r_R``): every feasible path is also a path with a
curvature bound per side, and the bound is at least the shortest of those (:mod:`companion.planner._bound_side`,
proved there from Pontryagin's principle: the six words with a radius per side, or ``pi (r_L + r_R)``), with the
fast-start terms taken per side. The larger of this and the bound above is the bound.

**Where it is still loose.** The reachable set is relaxed to its convex hull (a heading history may chatter
inside its intervals), widened by its bins, and the split forgets that the vehicle at ``s`` may still be faster
than v_min. On seed 3's plans that stay uncertified the sampled minimum sits at a support point, whose heading
history (brake hard, keep the heading of each interval nearest the support direction) the vehicle can fly, up to
the bins' widening, before the v_min word: there the bound is close to a flyable path and the rest of the gap is
the plan's. The plan's message says what the bound turns at.

**A vehicle that can hover** (``v_min = 0``): no curvature bound holds, and the bound degenerates to the distance
to the circle (:mod:`companion.planner._hover`).

**A plan shorter than the bound.** The planner holds the limits exactly at the samples and within a fraction of a
per cent between them (:mod:`companion.planner.check`), so a plan may come out a little shorter than a bound for
paths that hold them everywhere; where the shortest path switches between Dubins words (two turn circles just
touching at ``r_min``, just apart at 0.25 % less) a 0.25 % tighter turn buys 3 % of length. Such a plan is
compared with :func:`held_limits_bound_m` instead: the same bound for the limits relaxed by the plan's own
measured excess ``e`` (v_min and r_min by ``1 / (1 + e)``, v_max and both boxes by ``1 + e``). The plan keeps
those limits everywhere, so that bound is proven for it and for every path as loose as it; the thesis set's
plans (at most 0.03 % under the bound) never need it.

**Flight time.** Along any feasible path the speed grows no faster than the body-x box allows and never beyond
v_max, so ``v(t) <= min(v_max, v0 + a_x,hi t)`` and the distance flown by time T is at most the integral of that.
A transfer at least ``L`` long (the length bound) therefore takes at least the T at which that integral reaches
``L`` (:func:`min_time_s`): the time plan's lower bound and gap.
"""

from __future__ import annotations

import math
from dataclasses import replace
from functools import partial

from companion.planner._bound_reach import reach_bounds_m
from companion.planner._bound_side import side_lengths_to_circle, side_radii_m
from companion.planner._bound_start import braking_distance_m, fast_start_bound_m, min_length_to_circle
from companion.planner._hover import distance_to_circle_m
from companion.planner._types import Direction, Scenario
from companion.planner.dubins import shortest_path_to_circle

__all__ = ["BELOW_BOUND_TOL", "held_limits_bound_m", "lower_bound_m", "min_time_s"]

#: A plan more than this fraction shorter than :func:`lower_bound_m` is compared with :func:`held_limits_bound_m`
#: (module docstring): half the 1 % within which a plan counts as certified, well above the 0.03 % by which the
#: thesis set's plans sit under the bound.
BELOW_BOUND_TOL = 0.005
#: where the reachable-set bound splits a fast start's path, as fractions of its braking distance
_SPLITS = (1.0,)


def lower_bound_m(scenario: Scenario, directions: list[Direction]) -> float:
    """The length no feasible transfer arriving in one of ``directions`` can beat, m (module docstring)."""
    if scenario.limits.can_hover:
        return distance_to_circle_m(scenario)
    s0, c, lim = scenario.start, scenario.circle, scenario.limits
    r = lim.bound_turn_radius_m
    r_left, r_right = side_radii_m(lim.v_min_mps, lim.accel_body_y_mps2, lim.r_min_m)
    s_b = braking_distance_m(lim, s0.speed_mps)
    # the reachable-set bound needs a start that turns less tightly than at v_min on some side
    weak_start = s_b > 0.0 and side_radii_m(s0.speed_mps, lim.accel_body_y_mps2, lim.r_min_m) != (r_left, r_right)
    # the curvature-K_f bound from the start itself; the search that also samples the arrival points next to the
    # start (min_length_to_circle) never misses the narrow basin of a start close to the circle
    old_m = {
        d: min(
            shortest_path_to_circle(s0.position_ne, s0.heading_rad, c.centre_ne, c.radius_m, d, r).length_m,
            min_length_to_circle(s0.position_ne[None, :], s0.heading_rad, c.centre_ne, c.radius_m, d, r),
        )
        for d in directions
    }
    # the arguments both fast-start terms begin with: the limits, the start (local NED) and the circle
    start_and_circle = (lim, s0.position_ne, s0.speed_mps, s0.heading_rad, c.centre_ne, c.radius_m)
    out = math.inf
    # least old bound first: a direction's bound is at least its old one, so once that is not below the least
    # bound so far the direction cannot lower it, and its fast-start terms (tens of ms) are not computed
    for d in sorted(directions, key=old_m.__getitem__):
        old = old_m[d]
        if old >= out:
            continue
        reach: dict[str, float] = {}
        if weak_start:  # the reachable-set bound, for the transfers at least s_b long
            reach = reach_bounds_m(*start_and_circle, [d], (r_left, r_right), [f * s_b for f in _SPLITS])
        long_m = reach.get(d, 0.0)
        fast_start = partial(
            fast_start_bound_m,
            *start_and_circle,
            d,
            long_bound_m=long_m,
            compress=long_m <= 0.0,  # the reachable set is rarely below the compression, and then by < 0.5 %
        )
        bound = fast_start(old_bound_m=old)
        if r_left != r_right:  # a box tighter on one side even at v_min: the per-side words (_bound_side)
            side = side_lengths_to_circle(
                s0.position_ne[None, :], s0.heading_rad, c.centre_ne, c.radius_m, d, r_left, r_right
            )
            bound = max(bound, fast_start(old_bound_m=max(old, side), side_radii_m=(r_left, r_right)))
        out = min(out, bound)
    return out


def held_limits_bound_m(scenario: Scenario, directions: list[Direction], excess: float) -> float:
    """:func:`lower_bound_m` for the scenario's limits relaxed by the fraction ``excess`` (module docstring: a
    plan that keeps its limits only to within ``excess`` between samples is at least this long), m."""
    lim = scenario.limits
    grow = 1.0 + max(0.0, excess)
    held = replace(
        lim,
        v_min_mps=lim.v_min_mps / grow,
        v_max_mps=lim.v_max_mps * grow,
        accel_body_x_mps2=(lim.accel_body_x_mps2[0] * grow, lim.accel_body_x_mps2[1] * grow),
        accel_body_y_mps2=(lim.accel_body_y_mps2[0] * grow, lim.accel_body_y_mps2[1] * grow),
        r_min_m=lim.r_min_m / grow,
    )
    return lower_bound_m(replace(scenario, limits=held), directions)


def min_time_s(length_m: float, v0_mps: float, v_max_mps: float, accel_mps2: float) -> float:
    """Least time to fly ``length_m`` from speed ``v0_mps``, accelerating at most ``accel_mps2`` up to ``v_max_mps``
    (module docstring), s."""
    if length_m <= 0.0:
        return 0.0
    v0 = min(v0_mps, v_max_mps)
    t1 = (v_max_mps - v0) / accel_mps2  # time to reach v_max
    s1 = v0 * t1 + 0.5 * accel_mps2 * t1 * t1
    if length_m <= s1:
        return (math.sqrt(v0 * v0 + 2.0 * accel_mps2 * length_m) - v0) / accel_mps2
    return t1 + (length_m - s1) / v_max_mps
