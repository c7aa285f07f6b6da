"""The true shortest curvature-bounded path to the target circle, as a planner in its own right.

It is :func:`companion.planner.dubins.shortest_path_to_circle` (turn radius ``limits.turn_radius_m``), flown at
constant speed (``v_min`` unless asked otherwise) and sampled into a :class:`Plan`. Its length is the continuous
lower bound for every feasible transfer, so the plan's ``lower_bound_m`` is its own length and its gap is 0.
It is also the fast stand-in planner of the service's tests (milliseconds, feasible by construction when flown
at the start speed put into ``[v_min, v_max]``: curvature ``<= 1 / turn_radius``); flights use the real planner.

Frames: local NED (see :mod:`companion.baselines._path`). Pure: no I/O, no clock.
"""

from __future__ import annotations

from companion.baselines._path import Piece, PiecewisePath, check_baseline_scenario, heading_of, plan_from_path
from companion.errors import ScenarioError
from companion.planner import Plan, Scenario
from companion.planner.dubins import DubinsPath, DubinsToCircle, shortest_path_to_circle

PLANNER = "dubins"

_CURVATURE_SIGN = {"L": -1.0, "R": 1.0, "S": 0.0}


def pieces_of(path: DubinsPath) -> tuple[Piece, ...]:
    """A Dubins path's segments as signed-curvature pieces (``R`` = right = +1/turn radius)."""
    return tuple(
        Piece(_CURVATURE_SIGN[s.kind] / path.radius_of(s.kind), s.length_m) for s in path.segments if s.length_m > 0.0
    )


def dubins_to_circle(scenario: Scenario) -> DubinsToCircle:
    """The shortest path from the scenario's start pose to a tangent pose on its circle (asked direction)."""
    start = scenario.start
    return shortest_path_to_circle(
        start.position_ne,
        heading_of(start.velocity_ne),
        scenario.circle.centre_ne,
        scenario.circle.radius_m,
        scenario.circle.direction,
        scenario.limits.turn_radius_m,
    )


def plan_dubins(scenario: Scenario, *, sample_dt_s: float = 1.0, speed_mps: float | None = None) -> Plan:
    """The shortest curvature-bounded path to the circle, flown at constant speed.

    Parameters
    ----------
    scenario : the transfer (start pose and target circle in local NED).
    sample_dt_s : nominal time step of the returned samples, s.
    speed_mps : the constant speed flown, m/s, within ``[v_min, v_max]``; default ``v_min``.

    Returns
    -------
    Plan with ``planner="dubins"``, ``status="optimal"``, ``lower_bound_m`` = its length, ``gap`` = 0.
    """
    check_baseline_scenario(scenario)
    lim = scenario.limits
    if speed_mps is not None and not lim.v_min_mps <= speed_mps <= lim.v_max_mps:
        raise ScenarioError(
            "speed_mps", f"must be within [v_min, v_max] = [{lim.v_min_mps}, {lim.v_max_mps}], got {speed_mps}"
        )
    best = dubins_to_circle(scenario)
    p = best.path
    path = PiecewisePath(p.start_ne, p.start_heading_rad, pieces_of(p))
    return plan_from_path(
        scenario,
        path,
        planner=PLANNER,
        arrival_direction=best.arrival_direction,
        status="optimal",
        message=f"Dubins word {p.word} to the circle, turn radius {p.turn_radius_m:.1f} m",
        lower_bound_m=p.length_m,
        sample_dt_s=sample_dt_s,
        speed_mps=speed_mps,
    )
