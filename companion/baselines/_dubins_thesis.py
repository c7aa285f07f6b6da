"""The thesis' Dubins comparison (Section 4.3): round the initial circle to a tangent line, then straight.

Geometry (what Table 4.1 encodes). Between the initial circle (flown ccw in the thesis) and the target circle
there are two tangent lines that leave the initial circle in its direction of travel: the *outer* one, which
arrives on the target circle in the same sense (thesis: leaves at -90 deg, 1500 m long), and the *inner* one,
which arrives in the opposite sense (leaves at -48.19 deg, 1118.04 m long; ``cos 48.19 deg = 2/3``). The thesis'
cost is ``r |theta - theta_exit| + L`` with the exit chosen by the rule of Section 4.3:

* ``theta`` between the outer and the inner departure points (thesis ``-90 < theta <= -48.19``): fly *forward*
  round the circle to the inner departure point, then the inner tangent (e.g. -75 deg: 233.96 + 1118.04 =
  1352.00 m);
* otherwise: the arc *back* to the outer departure point, then the outer tangent (e.g. -45 deg: 45 deg of arc =
  392.70 m, + 1500 = 1892.70 m; 60 deg: 150 deg of arc, + 1500 = 2809.00 m).

In both cases the arc is the shorter way round to the departure point (``|theta - theta_exit| <= 180 deg``), which
is how this planner generalises the rule (when only one tangent is allowed it is the exit, and the arc is still
the shorter way round).

The second case runs the arc against the initial circle's direction of travel, which a fixed-wing vehicle flying
that circle cannot do: it prices the path the vehicle *would* have flown had it left from the outer point. With
``accounting="thesis"`` (the default) this planner reproduces Table 4.1 exactly; in that second case the plan's
``status`` is ``"infeasible"`` (its length is the thesis' number, its samples the geometry: the arc flown
backwards, a cusp, the tangent line; the message says so). ``accounting="forward"`` is the flyable version: keep flying
round in the circle's own direction to whichever departure point gives the shorter total.

Frames as in :mod:`companion.baselines._path` (local NED). Pure: no I/O, no clock.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import numpy as np

from companion.baselines._path import (
    SENSE,
    Piece,
    PiecewisePath,
    check_baseline_scenario,
    directions_of,
    forward_angle,
    heading_of,
    infeasible_plan,
    perp,
    plan_from_path,
)
from companion.errors import ScenarioError
from companion.planner import Direction, Plan, Scenario, TargetCircle

PLANNER = "dubins-thesis"
Accounting = Literal["thesis", "forward"]


def tangent_departure(
    c0_ne: np.ndarray, r0_m: float, sense0: int, c1_ne: np.ndarray, r1_m: float, sense1: int
) -> tuple[np.ndarray, float] | None:
    """The tangent line leaving circle 0 (flown in ``sense0``) and joining circle 1 in ``sense1``.

    Returns the unit radial ``u0`` (from ``c0``) of the departure point and the line's length (m), or ``None``
    when that tangent does not exist. Senses: +1 cw, -1 ccw (seen from above, NED).
    """
    d_vec = np.asarray(c1_ne, dtype=float) - np.asarray(c0_ne, dtype=float)
    d = float(np.hypot(*d_vec))
    k = r1_m * sense0 * sense1 - r0_m
    if d <= 1e-9 or abs(k) > d:
        return None
    e = d_vec / d
    cos_a = -k / d
    sin_a = -sense0 * math.sqrt(max(0.0, 1.0 - cos_a * cos_a))
    u0 = cos_a * e + sin_a * perp(e)
    return u0, math.sqrt(max(0.0, d * d - k * k))


def initial_circle_of(scenario: Scenario, direction: Direction) -> TargetCircle:
    """The circle of radius ``limits.turn_radius_m`` through the start, tangent to the start velocity, flown in ``direction``."""
    r = scenario.limits.turn_radius_m
    v = scenario.start.velocity_ne / scenario.start.speed_mps
    centre = scenario.start.position_ne + SENSE[direction] * r * perp(v)
    return TargetCircle(north_m=float(centre[0]), east_m=float(centre[1]), radius_m=r, direction=direction)


def plan_dubins_thesis(
    scenario: Scenario,
    *,
    initial_circle: TargetCircle | None = None,
    accounting: Accounting = "thesis",
    sample_dt_s: float = 1.0,
) -> Plan:
    """The thesis' Dubins transfer: round the initial circle to a tangent line, then straight to the target circle.

    Parameters
    ----------
    scenario : the transfer; the start must lie on ``initial_circle`` moving in its direction.
    initial_circle : the circle the vehicle is flying (local NED, direction ``cw``/``ccw``); default: the
        minimum-radius (``limits.turn_radius_m``) ccw circle through the start, as in the thesis.
    accounting : ``"thesis"`` reproduces Table 4.1 (may fly the arc backwards, see the module docstring);
        ``"forward"`` only flies the circle in its own direction.
    sample_dt_s : nominal time step of the returned samples, s (flown at constant ``v_min``).

    Returns
    -------
    Plan with ``planner="dubins-thesis"``; ``status="infeasible"`` when no tangent line exists.
    """
    check_baseline_scenario(scenario)
    if accounting not in ("thesis", "forward"):
        raise ScenarioError("accounting", f"must be 'thesis' or 'forward', got {accounting!r}")
    init = initial_circle if initial_circle is not None else initial_circle_of(scenario, "ccw")
    if init.direction not in ("cw", "ccw"):
        raise ScenarioError("initial_circle.direction", f"must be 'cw' or 'ccw', got {init.direction!r}")
    s0 = SENSE[init.direction]
    c0 = init.centre_ne
    p = scenario.start.position_ne
    radial = p - c0
    dist = float(np.hypot(*radial))
    if abs(dist - init.radius_m) > 1e-3 * init.radius_m + 1e-6:
        raise ScenarioError(
            "start", f"must lie on the initial circle (distance to its centre {dist:.3f} m, radius {init.radius_m} m)"
        )
    u_start = radial / dist
    c1 = scenario.circle.centre_ne
    options: dict[str, tuple[Direction, np.ndarray, float]] = {}
    for arrival in directions_of(scenario):
        t = tangent_departure(c0, init.radius_m, s0, c1, scenario.circle.radius_m, SENSE[arrival])
        if t is not None:
            options["outer" if SENSE[arrival] == s0 else "inner"] = (arrival, t[0], t[1])
    if not options:
        return infeasible_plan(
            scenario, planner=PLANNER, message="no tangent line joins the initial circle to the target circle"
        )

    r0 = init.radius_m
    reverse = False
    if accounting == "forward":
        best = min(options.values(), key=lambda o: r0 * float(forward_angle(u_start, o[1], s0)) + o[2])
        arrival, u_exit, line_m = best
        arc = float(forward_angle(u_start, u_exit, s0))
    else:
        chosen = None
        if "inner" in options and "outer" in options:
            window = float(forward_angle(options["outer"][1], options["inner"][1], s0))
            ahead = float(forward_angle(options["outer"][1], u_start, s0))
            if 1e-9 < ahead <= window + 1e-9:
                chosen = options["inner"]
        if chosen is None:
            chosen = options.get("outer", options.get("inner"))
            assert chosen is not None
        # the shorter way round to the chosen departure point: every entry of Table 4.1 is r |theta - theta_exit|
        forward = float(forward_angle(u_start, chosen[1], s0))
        backward = float(forward_angle(chosen[1], u_start, s0))
        reverse = backward < forward and backward > 1e-12
        arc = backward if reverse else forward
        arrival, u_exit, line_m = chosen

    v_dir = scenario.start.velocity_ne / scenario.start.speed_mps
    p_start = (float(p[0]), float(p[1]))
    if not reverse:
        path = PiecewisePath(p_start, heading_of(v_dir), (Piece(s0 / r0, r0 * arc), Piece(0.0, line_m)))
        message = f"{math.degrees(arc):.2f} deg round the initial circle, then the tangent line ({line_m:.2f} m)"
        return plan_from_path(
            scenario, path, planner=PLANNER, arrival_direction=arrival, message=message, sample_dt_s=sample_dt_s
        )
    # the thesis' accounting: the arc back to the departure point (flown against the circle's direction), a cusp,
    # then the tangent line. Not flyable: returned as "infeasible", with its geometry for the figures.
    back = PiecewisePath(p_start, heading_of(-v_dir), (Piece(-s0 / r0, r0 * arc),))
    exit_ne = c0 + r0 * u_exit
    line = PiecewisePath((float(exit_ne[0]), float(exit_ne[1])), heading_of(s0 * perp(u_exit)), (Piece(0.0, line_m),))
    message = (
        f"thesis accounting: {math.degrees(arc):.2f} deg of the initial circle flown against its direction, a cusp, "
        f"then the tangent line ({line_m:.2f} m); not flyable from this start (accounting='forward' is)"
    )
    plan = plan_from_path(
        scenario, (back, line), planner=PLANNER, arrival_direction=arrival, message=message, sample_dt_s=sample_dt_s
    )
    return dataclasses.replace(plan, status="infeasible")
