"""One search strategy per cost: which stages run, which warm paths a plan rules out, and how a plan is chosen.

:data:`STRATEGIES` is the only place the planner tells the costs apart (the stages of
:mod:`companion.planner._stages` know nothing of them):

* ``distance``: distance searches, other Dubins words, refinement on a finer grid; the shortest plan (to 0.1 m),
  ties broken by time;
* ``time``: the same distance searches and words, then the time plans below the distance plan
  (:func:`~companion.planner._stages.time_plans`); the distance plans stay candidates, so the quickest plan is
  never slower than the shortest one; the quickest plan, ties broken by length;
* ``speed``: the speed search (:mod:`companion.planner._speed`: the kink of the cost curve at the slowest
  profile's duration, a few warm-started probes round it); the least integral of speed squared.

A ``distance`` plan already certified (within ``certify_rel`` of the bound, which holds for every direction) rules
out the other direction's warm path: it could win at most that. Otherwise a warm path is ruled out by its length;
a vehicle that can hover has warm paths whose lengths bound nothing (:mod:`companion.planner._hover`), so for
``distance`` and ``time`` none is ruled out that way.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from companion.planner._search import Candidate, DirectionSearch, speed_squared_integral
from companion.planner._stages import (
    Built,
    PlanContext,
    distance_search,
    finer_grid_refinement,
    other_word_searches,
    speed_search,
    time_plans,
)
from companion.planner._types import CostKind
from companion.planner.dubins import DubinsToCircle

__all__ = ["STRATEGIES", "CostStrategy"]

Stage = Callable[[PlanContext, list[Candidate]], list[Candidate]]


@dataclass(frozen=True, slots=True)
class CostStrategy:
    """How one cost is planned (module docstring)."""

    cost: CostKind
    #: one warm path's search (stage 3)
    search: Callable[[DirectionSearch], list[Candidate]]
    #: True when no plan along the warm path can beat the candidate by enough to search it
    dominated: Callable[[Candidate, DubinsToCircle, PlanContext], bool]
    #: the stages after the direction searches, in order, each from the candidates so far to the next ones
    after: tuple[Stage, ...]
    #: the order in which sound plans are chosen (least first)
    key: Callable[[Built], tuple[float, float]]
    #: the plan's ``cost`` value
    value: Callable[[Built], float]


def _with_other_words(ctx: PlanContext, candidates: list[Candidate]) -> list[Candidate]:
    return candidates + other_word_searches(ctx, candidates) if candidates else candidates


def _with_refinement(ctx: PlanContext, candidates: list[Candidate]) -> list[Candidate]:
    if not candidates or ctx.budget.exhausted:
        return candidates
    return candidates + finer_grid_refinement(ctx, candidates)


def _with_time_plans(ctx: PlanContext, candidates: list[Candidate]) -> list[Candidate]:
    return time_plans(ctx, candidates) + candidates


def _length_dominated(best: Candidate, db: DubinsToCircle, ctx: PlanContext) -> bool:
    # certified: within certify_rel of the bound for every direction, so the other one can win at most that (and
    # a long transfer's search costs as much again); else db's length bounds its plans' (not a hover vehicle's)
    certified = best.result.cost <= ctx.lower_bound_m * (1 + ctx.options.certify_rel)
    return certified or (not ctx.scenario.limits.can_hover and best.result.cost <= db.length_m)


def _time_dominated(best: Candidate, db: DubinsToCircle, ctx: PlanContext) -> bool:
    lim = ctx.scenario.limits
    return not lim.can_hover and best.result.t_f_s <= db.length_m / lim.v_max_mps


def _speed_dominated(best: Candidate, db: DubinsToCircle, ctx: PlanContext) -> bool:
    return best.result.cost <= ctx.scenario.limits.v_min_mps * db.length_m  # integral of v^2 >= v_min * length


STRATEGIES: dict[CostKind, CostStrategy] = {
    "distance": CostStrategy(
        cost="distance",
        search=distance_search,
        dominated=_length_dominated,
        after=(_with_other_words, _with_refinement),
        key=lambda b: (round(b.length_m, 1), b.duration_s),
        value=lambda b: b.length_m,
    ),
    "time": CostStrategy(
        cost="time",
        search=distance_search,
        dominated=_time_dominated,
        after=(_with_other_words, _with_time_plans),
        key=lambda b: (b.duration_s, b.length_m),
        value=lambda b: b.duration_s,
    ),
    "speed": CostStrategy(
        cost="speed",
        search=speed_search,
        dominated=_speed_dominated,
        after=(),
        key=lambda b: (speed_squared_integral(b.samples), b.duration_s),
        value=lambda b: speed_squared_integral(b.samples),
    ),
}
