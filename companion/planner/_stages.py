"""The shooting planner's stages, in the order :func:`companion.planner._shooting._plan` runs them.

Each stage is a function of the plan's :class:`PlanContext` (scenario, options, directions, bound, budget) and
the candidates so far; the cost decides which stages run and how the plan is chosen
(:mod:`companion.planner._strategy`):

1. :func:`holdable_directions`: the arrival directions asked for whose orbit the vehicle can hold;
2. :func:`warm_paths`: the analytic shortest paths to warm-start from, one or both directions;
3. :func:`direction_searches`: one outer search over t_f per warm path (:class:`~companion.planner._search.
   DirectionSearch`), on wider warm paths if none finds a feasible plan; then :func:`other_word_searches` from
   other Dubins words when the plan is far above the bound;
4. per cost: :func:`finer_grid_refinement` (distance) or :func:`time_plans` (time);
5. :func:`build_and_check` (samples, the independent check, length and duration) and :func:`select`.

Every stage spends from the plan's one :class:`~companion.planner._budget.Budget` and stops when it is
``exhausted``: SLSQP iterations, and in the service also a wall-clock deadline (the only place wall time decides
anything, and a plan cut off by it says so).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from companion.planner._bound import min_time_s
from companion.planner._budget import Budget
from companion.planner._fixed_path import fixed_path_profile
from companion.planner._hover import warm_heading_rad, warm_turn_radius_m
from companion.planner._options import PlannerOptions
from companion.planner._search import (
    Candidate,
    DirectionSearch,
    candidate_samples,
    path_length_m,
    scenario_turn_radius_m,
    solver_limits,
)
from companion.planner._speed import search_speed
from companion.planner._types import CostKind, Direction, PlanSamples, Scenario
from companion.planner._warm_side import side_path_to_circle
from companion.planner.check import check_samples
from companion.planner.dubins import DubinsToCircle, shortest_path_to_circle, shortest_path_to_circle_per_word

__all__ = [
    "Built",
    "PlanContext",
    "build_and_check",
    "direction_searches",
    "distance_search",
    "finer_grid_refinement",
    "holdable_directions",
    "least_flight_time_s",
    "other_word_searches",
    "select",
    "speed_search",
    "time_plans",
    "warm_paths",
]


@dataclass(slots=True)
class PlanContext:
    """What every stage of one plan reads: the scenario and options, the arrival directions it may use, the
    warm-start radius and heading, the length bound, and the budget they all spend from."""

    scenario: Scenario
    options: PlannerOptions
    cost: CostKind
    directions: list[Direction]
    lower_bound_m: float
    budget: Budget
    turn_radius_m: float = 0.0
    heading_rad: float = 0.0
    warm: list[DubinsToCircle] = field(default_factory=list)  #: the warm paths at ``turn_radius_m`` (stage 2)

    def __post_init__(self) -> None:
        lim, circle = self.scenario.limits, self.scenario.circle
        self.turn_radius_m = warm_turn_radius_m(lim, circle.radius_m)
        self.heading_rad = warm_heading_rad(self.scenario, self.directions, self.turn_radius_m)


def holdable_directions(scenario: Scenario) -> tuple[list[Direction], str]:
    """Stage 1: the asked arrival directions whose orbit the vehicle can hold (its turn radius that way, with
    an asymmetric lateral box, fits the circle), and if there are none, why (else '')."""
    lim, circle = scenario.limits, scenario.circle
    holdable = [d for d in ("cw", "ccw") if circle.radius_m >= lim.turn_radius_for_m(d) * (1 - 1e-9)]
    asked: list[Direction] = ["cw", "ccw"] if circle.direction == "either" else [circle.direction]
    directions = [d for d in asked if d in holdable]
    if directions:
        return directions, ""
    return [], (
        f"circle.radius_m {circle.radius_m:g} m is tighter than the vehicle can turn {circle.direction} "
        f"({lim.turn_radius_for_m(asked[0]):g} m with its lateral box): it could not hold the orbit"
    )


def warm_paths(ctx: PlanContext, radius_m: float) -> list[DubinsToCircle]:
    """Stage 2: the analytic shortest paths turning at ``radius_m``, shortest first: the one direction asked, or
    both when the longer is within ``both_directions_within`` (+1 m) of the shorter. A fixed-wing whose lateral
    box is tighter on one side turns each way at that side's own radius (scaled as ``radius_m`` is from the
    warm radius), which it can fly at v_min (:mod:`companion.planner._warm_side`)."""
    s0, circle, lim = ctx.scenario.start, ctx.scenario.circle, ctx.scenario.limits
    # a fixed-wing whose box is tighter on one side: each side's own radius (companion.planner._warm_side)
    scale = radius_m / ctx.turn_radius_m
    r_left_m, r_right_m = lim.turn_radius_for_m("ccw") * scale, lim.turn_radius_for_m("cw") * scale
    per_side = not lim.can_hover and abs(r_left_m - r_right_m) > 1e-9 * radius_m

    def path(direction: Direction) -> DubinsToCircle:
        if per_side:
            return side_path_to_circle(
                s0.position_ne, ctx.heading_rad, circle.centre_ne, circle.radius_m, direction, r_left_m, r_right_m
            )
        return shortest_path_to_circle(
            s0.position_ne, ctx.heading_rad, circle.centre_ne, circle.radius_m, direction, radius_m
        )

    if len(ctx.directions) == 1:
        return [path(ctx.directions[0])]
    both = sorted((path(d) for d in ("cw", "ccw")), key=lambda d: d.length_m)
    if both[1].length_m <= both[0].length_m * (1 + ctx.options.both_directions_within) + 1.0:
        return both
    return both[:1]


def distance_search(search: DirectionSearch) -> list[Candidate]:
    """One direction's distance search (:meth:`DirectionSearch.search_distance`): its plan at the best t_f and,
    if the walk moved it, the one before (refinement tries both). The ``time`` cost runs it too."""
    t_f = search.search_distance()
    found = (search.candidate(t) for t in dict.fromkeys([t_f, search.unpolished_t_f]))
    return [c for c in found if c is not None and c.feasible]


def speed_search(search: DirectionSearch) -> list[Candidate]:
    """One direction's ``speed`` search (:func:`companion.planner._speed.search_speed`)."""
    cand = search.candidate(search_speed(search))
    return [cand] if cand is not None and cand.feasible else []


def direction_searches(
    ctx: PlanContext,
    search: Callable[[DirectionSearch], list[Candidate]],
    dominated: Callable[[Candidate, DubinsToCircle, PlanContext], bool],
) -> list[Candidate]:
    """Stage 3: ``search`` from each warm path, skipping those ``dominated`` by the first plan found.

    A zero-order-hold path cannot follow an arc of exactly the minimum radius while keeping speed and curvature
    between samples, so where the analytic path only just touches the circle its discrete twin misses it. If no
    final time is feasible, it warm-starts again from the analytic paths for a slightly wider turn radius
    (``warm_radius_inflation``).
    """
    found: list[Candidate] = []
    for inflate in ctx.options.warm_radius_inflation:
        paths = ctx.warm if inflate == 1.0 else warm_paths(ctx, ctx.turn_radius_m * inflate)
        for db in paths:
            if found and dominated(min(found, key=lambda c: c.result.cost), db, ctx):
                continue
            if ctx.budget.exhausted:
                break
            found += search(
                DirectionSearch(
                    ctx.scenario, db, ctx.cost, ctx.options, lower_bound_m=ctx.lower_bound_m, budget=ctx.budget
                )
            )
        if found:
            break
    return found


def other_word_searches(ctx: PlanContext, shortest: list[Candidate]) -> list[Candidate]:
    """Stage 3: searches warm-started from other Dubins words, when the shortest plan is far above the bound.

    The shortest word can be one the vehicle cannot fly: it starts too fast to turn at the v_min radius, and its
    plan ends up far longer than the bound. Another word, a little longer on paper, may then be the shortest
    flyable shape (random-3-106: the LRL bound is 1198 m, its plan 1393 m; the RSL word is 1204 m and its plan
    1219 m). Words are tried shortest first, only those that first turn the other way from the words already
    searched (the first turn is what a fast start cannot fly) and are ``other_words_above`` shorter than the
    shortest plan so far, at most ``other_words_max`` of them, each with ``other_words_iter_budget`` SLSQP
    iterations of its own (on top of the shared budget, so that the ``time`` cost, whose searches spend more,
    searches the same words as ``distance``). Returns those distance searches' plans.
    """
    scenario, options, directions, budget = ctx.scenario, ctx.options, ctx.directions, ctx.budget
    lower_bound_m = ctx.lower_bound_m
    best = min(c.result.cost for c in shortest)  # path length, m (the inner cost of distance and time)
    if best <= lower_bound_m * (1 + options.other_words_above):
        return []
    s0, circle = scenario.start, scenario.circle
    asked = "either" if len(directions) == 2 else directions[0]
    words = shortest_path_to_circle_per_word(
        s0.position_ne, ctx.heading_rad, circle.centre_ne, circle.radius_m, asked, ctx.turn_radius_m
    )
    first_turns = {_first_turn(db) for db in ctx.warm}
    out: list[Candidate] = []
    tried = 0
    for db in words:
        if tried >= options.other_words_max or budget.past_deadline:
            break
        if db.length_m >= best * (1 - options.other_words_above) or _first_turn(db) in first_turns:
            continue
        tried += 1
        first_turns.add(_first_turn(db))
        own = budget.own(options.other_words_iter_budget)  # a speculative search: it may not spend much
        search = DirectionSearch(scenario, db, ctx.cost, options, lower_bound_m=lower_bound_m, budget=own)
        found = distance_search(search)
        budget.spend(options.other_words_iter_budget - own.iterations)
        out += found
        if found:
            best = min(best, min(c.result.cost for c in found))
        if best <= lower_bound_m * (1 + options.other_words_above):
            break
    return out


def _first_turn(db: DubinsToCircle) -> str:
    """``L`` or ``R``: the way the path first turns, ignoring segments shorter than a metre ('' if it never turns)."""
    return next((seg.kind for seg in db.path.segments if seg.kind != "S" and seg.length_m > 1.0), "")


def time_plans(ctx: PlanContext, shortest: list[Candidate]) -> list[Candidate]:
    """Stage 4 of the ``time`` cost: from the distance plan along which the quickest speed profile is quickest
    (:mod:`companion.planner._fixed_path`), a search below its final time (:meth:`DirectionSearch.search_time`)."""
    scenario, options, budget = ctx.scenario, ctx.options, ctx.budget
    if not shortest or budget.exhausted:
        return []
    lim = solver_limits(scenario.limits, options.margin, scenario_turn_radius_m(scenario))
    profiles = [
        (fixed_path_profile(candidate_samples(c, scenario), lim, scenario.circle.radius_m, c.direction), c)
        for c in shortest
    ]
    profile, base = min(profiles, key=lambda pc: (pc[0].duration_s, pc[1].result.t_f_s))
    assert base.warm is not None
    search = DirectionSearch(scenario, base.warm, "time", options, lower_bound_m=ctx.lower_bound_m, budget=budget)
    found = (search.candidate(t) for t in search.search_time(profile, base, t_lower_s=least_flight_time_s(ctx)))
    return [c for c in found if c is not None and c.feasible]


def least_flight_time_s(ctx: PlanContext) -> float:
    """The least flight time a ``time`` plan is reported against, s: the length bound flown at the fastest speed
    profile (:func:`companion.planner._bound.min_time_s`; the plan's ``lower_bound_s``)."""
    lim, s0 = ctx.scenario.limits, ctx.scenario.start
    return min_time_s(ctx.lower_bound_m, s0.speed_mps, lim.v_max_mps, lim.accel_body_x_mps2[1])


def finer_grid_refinement(ctx: PlanContext, candidates: list[Candidate]) -> list[Candidate]:
    """Stage 4 of the ``distance`` cost: the best candidates solved again on a grid twice as fine, if short,
    uncertified and close (the better of the two refinements, or nothing).

    A short transfer has few steps of up to 2 s, and a zero-order hold that coarse cannot follow the shortest
    path closely (an arc flown as a few chords, each keeping the curvature limit between samples). If such a
    plan is not certified but within ``refine_max_gap`` of the bound (more is not the grid's doing), one inner
    solve on the finer grid improves it (:func:`_split_and_polish`). The two best candidates are refined: the
    coarse grid's best final time need not be the fine grid's; but once a refined plan is within
    ``refine_enough_rel`` of the bound (1 %, the certificate the benchmark counts), refinement stops.
    """
    scenario, options, budget, lower_bound_m = ctx.scenario, ctx.options, ctx.budget, ctx.lower_bound_m
    best_fine: Candidate | None = None
    for cand in sorted(candidates, key=lambda c: c.result.cost)[:2]:
        n = cand.problem.N
        gap = cand.result.cost / lower_bound_m - 1.0 if lower_bound_m > 0 else 0.0
        if not (options.certify_rel < gap <= options.refine_max_gap and n < options.refine_below_steps):
            continue
        if budget.exhausted:
            break
        fine = _split_and_polish(cand, scenario, options, lower_bound_m, budget)
        if (
            fine is not None
            and fine.result.cost < cand.result.cost
            and (best_fine is None or fine.result.cost < best_fine.result.cost)
        ):
            best_fine = fine
        if best_fine is not None and best_fine.result.cost <= lower_bound_m * (1 + options.refine_enough_rel):
            break  # within refine_enough_rel: the other refinement could win at most that, and costs as much again
    return [] if best_fine is None else [best_fine]


def _split_and_polish(
    cand: Candidate,
    scenario: Scenario,
    options: PlannerOptions,
    lower_bound_m: float,
    budget: Budget,
) -> Candidate | None:
    """``cand`` on a grid twice as fine at the same final time: one inner solve from its controls, each step split
    in two. The split controls fly exactly the same path, so the solve starts from a plan that is feasible but
    for the new samples (whose limits were held within the 0.25 % between-sample allowance) and only has to
    polish it. None if that solve is not feasible."""
    n = cand.problem.N
    lim = scenario.limits
    s0 = scenario.start
    radius = warm_turn_radius_m(lim, scenario.circle.radius_m)
    heading = warm_heading_rad(scenario, [cand.direction], radius)
    db = shortest_path_to_circle(
        s0.position_ne, heading, scenario.circle.centre_ne, scenario.circle.radius_m, cand.direction, radius
    )
    fine_opts = replace(options, min_steps=2 * n, max_steps=max(options.max_steps, 2 * n))
    search = DirectionSearch(scenario, db, cand.problem.cost, fine_opts, lower_bound_m=lower_bound_m, budget=budget)  # type: ignore[arg-type]
    t_f = cand.problem.T
    prob = search._problem(t_f)
    if 2 * n != prob.N:
        return None
    x0 = prob.variables(np.repeat(cand.result.accel_ne, 2, axis=0))
    _res, ok = search.evaluate(t_f, x0=x0, max_iter=options.refine_max_iter)
    if not ok:
        return None
    fine = search.candidate(t_f)
    assert fine is not None
    fine.outer = list(cand.outer) + fine.outer
    fine.refined_from_steps = n
    return fine


@dataclass(frozen=True, slots=True)
class Built:
    """A candidate turned into a plan's samples, with what the independent check found and its length/duration."""

    candidate: Candidate
    samples: PlanSamples
    problems: list[str]
    length_m: float
    duration_s: float


def build_and_check(candidates: list[Candidate], scenario: Scenario) -> list[Built]:
    """Stage 5: every candidate's samples, checked independently (:func:`companion.planner.check.check_samples`)."""
    out = []
    for cand in candidates:
        samples = candidate_samples(cand, scenario)
        out.append(
            Built(cand, samples, check_samples(samples, scenario), path_length_m(samples), float(samples.t_s[-1]))
        )
    return out


def select(built: list[Built], key: Callable[[Built], tuple[float, float]]) -> Built | None:
    """The sound plan (no problem found by the check) with the least ``key``, the first of equals; None if none is."""
    sound = [b for b in built if not b.problems]
    return min(sound, key=key) if sound else None
