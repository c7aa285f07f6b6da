"""The shooting planner: the thesis' split optimiser, warm-started and certified by the analytic bound.

:func:`plan_transfer` validates the scenario and runs the stages of :mod:`companion.planner._stages` (warm paths,
direction searches, other Dubins words, finer-grid refinement or time plans, build-check-select) in the order
the cost's strategy gives (:mod:`companion.planner._strategy`); one direction's outer search over the final time
is :mod:`companion.planner._search`, the inner solve at fixed final time :mod:`companion.planner._inner`.

A vehicle that can hover (``v_min = 0``) is planned by the same search with the rules of
:mod:`companion.planner._hover` (speed floor at the hover speed, warm start from rest, a one-step plan when it is
already on the circle, the degenerate lower bound).

The solver works on limits shrunk by a small margin so that the returned plan satisfies the true limits
strictly; the plan is then checked independently (:mod:`companion.planner.check`) and is only called
``optimal`` or ``feasible`` if it passes. Every choice between plans is made on SLSQP iteration counts, so a plan
does not depend on the machine's load; only the service's wall-clock budget (``time_budget_s``) can cut a search
short, and the plan's message then says so.
"""

from __future__ import annotations

import math
import time

from companion.planner._bound import BELOW_BOUND_TOL, held_limits_bound_m, lower_bound_m, min_time_s
from companion.planner._budget import Budget, budget_clock
from companion.planner._hover import hover_bound_note, on_circle_samples
from companion.planner._hover_join import direct_plan, join_plan
from companion.planner._options import DEFAULT_PLANNER_OPTIONS, IN_FLIGHT_PLANNER_OPTIONS, PlannerOptions
from companion.planner._search import path_length_m, speed_squared_integral
from companion.planner._stages import (
    PlanContext,
    build_and_check,
    direction_searches,
    holdable_directions,
    select,
    warm_paths,
)
from companion.planner._strategy import STRATEGIES
from companion.planner._switching import choose_cost
from companion.planner._types import CostKind, Direction, Plan, Scenario
from companion.planner._validate import validate_scenario
from companion.planner.check import DEFAULT_CHECK, between_excess, check_samples

__all__ = [
    "DEFAULT_PLANNER_OPTIONS",
    "IN_FLIGHT_PLANNER_OPTIONS",
    "PlannerOptions",
    "path_length_m",
    "plan_transfer",
    "plan_transfer_in_flight",
    "speed_squared_integral",
]


def plan_transfer(scenario: Scenario, *, options: PlannerOptions = DEFAULT_PLANNER_OPTIONS) -> Plan:
    """Plan the optimal transfer from ``scenario.start`` onto ``scenario.circle``.

    Parameters
    ----------
    scenario : Scenario
        Start state, target circle, vehicle limits and cost (local NED, m, m/s, m/s^2).
    options : PlannerOptions, optional

    Returns
    -------
    Plan
        ``status`` ``"optimal"`` (the solver converged and the plan passed the independent check),
        ``"feasible"`` (passed the check, solver stopped early) or ``"infeasible"`` (with the reason). Distance
        plans carry ``lower_bound_m`` (the analytic shortest path to the circle) and ``gap`` =
        ``length_m / lower_bound_m - 1``.

    Raises
    ------
    ScenarioError
        If the scenario is malformed or outside the limits (names the field and the limit).
    """
    t0 = time.perf_counter()
    validate_scenario(scenario)
    return _plan(scenario, options, t0)


def _plan(scenario: Scenario, options: PlannerOptions, t0: float) -> Plan:
    """:func:`plan_transfer` after validation; ``t0`` is when the plan was asked for (its solve time counts from it).

    The stages of :mod:`companion.planner._stages`, chosen and ordered by the cost's strategy
    (:mod:`companion.planner._strategy`)."""
    cost, why = choose_cost(scenario)
    strategy = STRATEGIES[cost]

    def elapsed_ms() -> float:
        return (time.perf_counter() - t0) * 1e3

    directions, refusal = holdable_directions(scenario)
    if not directions:
        return Plan(id=scenario.id, status="infeasible", cost_kind=cost, solve_time_ms=elapsed_ms(), message=refusal)
    if scenario.limits.can_hover:
        on_circle = _on_circle_plan(scenario, directions, cost, why, t0)
        if on_circle is not None:
            return on_circle
    # SLSQP iterations and wall-clock time this plan may spend, shared by every stage
    budget = Budget(
        options.outer_iter_budget,
        budget_clock() + options.time_budget_s if options.time_budget_s is not None else math.inf,
    )
    ctx = PlanContext(
        scenario=scenario,
        options=options,
        cost=cost,
        directions=directions,
        lower_bound_m=lower_bound_m(scenario, directions),
        budget=budget,
    )
    ctx.warm = warm_paths(ctx, ctx.turn_radius_m)
    candidates = direction_searches(ctx, strategy.search, strategy.dominated)
    for stage in strategy.after:
        candidates = stage(ctx, candidates)
    if not candidates and scenario.limits.can_hover:
        # a moving copter near the circle: its join, built directly (companion.planner._hover_join)
        joined = join_plan(scenario, directions, cost, why, t0)
        if joined is not None:
            return joined
    if not candidates:
        return Plan(
            id=scenario.id,
            status="infeasible",
            cost_kind=cost,
            lower_bound_m=ctx.lower_bound_m,
            solve_time_ms=elapsed_ms(),
            message=(
                "no feasible transfer found within the solver's iteration or time budget"
                if budget.exhausted
                else "no transfer satisfies the limits: the shooting solve found no feasible final time"
            )
            + (f" ({why})" if why else ""),
        )
    built = build_and_check(candidates, scenario)
    chosen = select(built, strategy.key)
    if chosen is None:
        return Plan(
            id=scenario.id,
            status="infeasible",
            cost_kind=cost,
            lower_bound_m=ctx.lower_bound_m,
            solve_time_ms=elapsed_ms(),
            message="the solver's best plan failed the independent check: " + "; ".join(built[0].problems),
        )
    cand, samples, length, duration = chosen.candidate, chosen.samples, chosen.length_m, chosen.duration_s
    lower_bound, lim, s0 = ctx.lower_bound_m, scenario.limits, scenario.start
    held_note = ""
    if not lim.can_hover and length < lower_bound * (1.0 - BELOW_BOUND_TOL):
        # shorter than any path that keeps the limits everywhere: compare it with the bound for the limits it
        # does keep (companion.planner._bound, "A plan shorter than the bound")
        excess = between_excess(samples, scenario)
        nominal, lower_bound = lower_bound, held_limits_bound_m(scenario, directions, excess)
        held_note = (
            f"; {100 * (1 - length / nominal):.1f}% shorter than the {nominal:.0f} m bound for the limits held "
            f"everywhere, since it keeps them only to within {100 * excess:.2f}% between samples and the shortest "
            f"path is that sensitive to the limits here: compared with the {lower_bound:.0f} m bound for "
            "the limits it keeps"
        )
    certified = cost == "distance" and length <= lower_bound * (1 + options.certify_rel)
    gap = length / lower_bound - 1.0 if lower_bound > 0 else 0.0
    # the least flight time: the length bound flown at the fastest speed profile (companion.planner._bound)
    lower_s = min_time_s(lower_bound, s0.speed_mps, lim.v_max_mps, lim.accel_body_x_mps2[1])
    message = f"{cost} plan, {cand.result.n_iter} SLSQP iterations at the chosen t_f"
    if cost == "time":
        gap = duration / lower_s - 1.0 if lower_s > 0 else 0.0  # a time plan's gap is in flight time
        message += (
            f", flight time {duration:.1f} s, {100 * gap:.1f}% above the least possible {lower_s:.1f} s (the length "
            "bound flown at the fastest speed profile; loose where the path must turn, which caps the speed)"
        )
    if certified:
        message += f", certified within {100 * gap:.2f}% of the shortest possible path"
        message += hover_bound_note(scenario, tight=True) if lim.can_hover else ""
    elif cost == "distance":
        message += f", {100 * gap:.2f}% above the lower bound"
        message += (
            hover_bound_note(scenario, tight=False) if lim.can_hover else _why_not_tight(scenario, ctx.turn_radius_m)
        )
    message += held_note
    if cand.refined_from_steps:
        message += f"; on a grid of {cand.problem.N} steps (refined from {cand.refined_from_steps})"
    if budget.past_deadline:
        message += "; the wall-clock budget ran out, so this is the best plan found by then"
    if why:
        message = f"{message}; {why}"
    return Plan(
        id=scenario.id,
        status="optimal" if (cand.result.success or certified) else "feasible",
        cost_kind=cost,
        cost=strategy.value(chosen),
        length_m=length,
        duration_s=duration,
        lower_bound_m=lower_bound,
        lower_bound_s=lower_s,
        gap=gap,
        arrival_direction=cand.direction,
        solve_time_ms=elapsed_ms(),
        message=message,
        samples=samples,
        planner="shooting",
        outer_search=tuple(sorted(cand.outer, key=lambda p: p.t_f_s)),
    )


def _on_circle_plan(
    scenario: Scenario, directions: list[Direction], cost: CostKind, why: str, t0: float
) -> Plan | None:
    """The one-step plan of a hover start already on the circle (:func:`companion.planner._hover.on_circle_samples`),
    if it passes the independent check; None otherwise (the shooting solve then plans it)."""
    for direction in directions:
        samples = on_circle_samples(scenario, direction, tangent_tol_rad=math.radians(DEFAULT_CHECK.tangent_tol_deg))
        if samples is None or check_samples(samples, scenario):
            continue
        duration = float(samples.t_s[-1])
        message = f"{cost} plan: already on the circle in a hover, one step of {duration:.2f} s gets it moving along it"
        return direct_plan(scenario, samples, direction, cost, "optimal", message, why=why, t0=t0)
    return None


def _why_not_tight(scenario: Scenario, bound_turn_r_m: float) -> str:
    """Why the lower bound may be loose for this scenario ('' if no reason is known).

    The bound turns at ``bound_turn_r_m`` both ways, or at each side's radius at v_min where the lateral box is
    tighter on one side; while a start faster than v_min brakes it follows the set the start can reach, relaxed
    to its convex hull (:mod:`companion.planner._bound`).
    """
    lim, v0 = scenario.limits, scenario.start.speed_mps
    ay_lo, ay_hi = lim.accel_body_y_mps2

    def radii(speed_mps: float) -> tuple[float, float]:  # (right = cw = body +y, left)
        return max(lim.r_min_m, speed_mps**2 / ay_hi), max(lim.r_min_m, speed_mps**2 / -ay_lo)

    loose = bound_turn_r_m * (1 + 1e-3)
    reasons = []
    right_m, left_m = radii(lim.v_min_mps)
    if max(right_m, left_m) > loose:
        reasons.append(
            f"the lateral box lets the vehicle turn no tighter than {right_m:.0f} m to the right and {left_m:.0f} m"
            " to the left even at v_min"
        )
    right_m, left_m = radii(v0)
    if max(right_m, left_m) > loose and v0 > lim.v_min_mps * (1 + 1e-3):
        reasons.append(
            f"at its start speed, {v0:.1f} m/s, it turns no tighter than {right_m:.0f} m to the right and"
            f" {left_m:.0f} m to the left until it has braked"
        )
    if not reasons:
        return ""
    cw_m, ccw_m = lim.turn_radius_for_m("cw"), lim.turn_radius_for_m("ccw")
    how = (
        f"turns at each side's own radius at v_min ({cw_m:.0f} m right, {ccw_m:.0f} m left)"
        if cw_m != ccw_m
        else f"turns at {bound_turn_r_m:.0f} m both ways"
    )
    if v0 <= lim.v_min_mps * (1 + 1e-3):
        return f" ({'; and '.join(reasons)}; the bound {how}, so it is not tight here)"
    return (
        f" ({'; and '.join(reasons)}; the bound {how} and, while the start brakes, follows the positions and headings"
        " it can reach, relaxed to their convex hull (companion.planner._bound): where the rest of the path is"
        " long that is close to a path it can fly and the gap mostly the plan's, else the bound is not tight here)"
    )


def plan_transfer_in_flight(scenario: Scenario) -> Plan:
    """:func:`plan_transfer` with :data:`IN_FLIGHT_PLANNER_OPTIONS` (an 8 s wall-clock budget)."""
    return plan_transfer(scenario, options=IN_FLIGHT_PLANNER_OPTIONS)
