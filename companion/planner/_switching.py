"""The thesis' switching cost (Section 5.2, eqs. 5.5-5.12): pick time, distance or speed squared.

* ``time`` when the vehicle is closer to the tracking circle's centre than ``r_min`` (eq. 5.9): it is too close
  to the target and should regain its orbit as quickly as possible;
* otherwise ``speed`` (minimum-speed transfer) when the heading condition of eq. 5.12 holds,
  ``|(phi_a - theta) - (phi_t - (pi/2 - theta)) + pi| <= psi`` with ``psi = pi/8``: the target is travelling
  towards the vehicle, which should slow down rather than overfly it;
* otherwise ``distance``.

The angles are the thesis' own, in its planar frame (x east, y north, counter-clockwise from +x): ``phi_a`` and
``phi_t`` the headings of vehicle and target (eqs. 5.5-5.6), ``theta`` the bearing from vehicle to target
(eq. 5.7). The expression in eq. 5.12 is wrapped to (-pi, pi] before its magnitude is taken. A target that is
not moving (speed below 0.1 m/s) has no heading and so is never "travelling towards" the vehicle.
"""

from __future__ import annotations

import math

from companion.errors import ScenarioError
from companion.planner._types import CostKind, Scenario

PSI_RAD = math.pi / 8.0
STILL_TARGET_MPS = 0.1


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


def heading_condition_rad(scenario: Scenario) -> float:
    """Magnitude of the wrapped eq. 5.12 expression, rad (NaN for a still target)."""
    tgt = scenario.target
    if tgt is None:
        raise ScenarioError("target", "required by cost 'switching'")
    s = scenario.start
    # thesis frame: x = east, y = north
    phi_a = math.atan2(s.v_north_mps, s.v_east_mps)
    if math.hypot(tgt.v_north_mps, tgt.v_east_mps) < STILL_TARGET_MPS:
        return math.nan
    phi_t = math.atan2(tgt.v_north_mps, tgt.v_east_mps)
    theta = math.atan2(tgt.north_m - s.north_m, tgt.east_m - s.east_m)
    return abs(_wrap((phi_a - theta) - (phi_t - (math.pi / 2.0 - theta)) + math.pi))


def choose_cost(scenario: Scenario) -> tuple[CostKind, str]:
    """The cost to plan with and, for ``switching``, why (empty otherwise)."""
    if scenario.cost != "switching":
        return scenario.cost, ""
    s, c = scenario.start, scenario.circle
    d_m = math.hypot(c.north_m - s.north_m, c.east_m - s.east_m)
    r_min = scenario.limits.r_min_m
    if d_m < r_min:
        return "time", f"switching: {d_m:.1f} m from the circle centre < r_min {r_min:g} m (eq. 5.9) -> time"
    cond = heading_condition_rad(scenario)
    if not math.isnan(cond) and cond <= PSI_RAD:
        return (
            "speed",
            f"switching: target heading towards the vehicle ({math.degrees(cond):.1f} deg <= 22.5 deg, eq. 5.12) -> speed",
        )
    return "distance", "switching: far from the circle and target not heading towards the vehicle -> distance"
