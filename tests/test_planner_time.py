"""The ``time`` cost's search below the distance plan (:meth:`DirectionSearch.search_time`, :func:`time_plans`).

Judged by the analytic bound on flight time (:func:`companion.planner._bound.min_time_s`), the distance plan
and the independent check, never by numbers read back from the search under test.
"""

from __future__ import annotations

import dataclasses

import pytest

from companion.planner import Scenario
from companion.planner import _inner as inner
from companion.planner._bound import lower_bound_m
from companion.planner._budget import Budget
from companion.planner._options import DEFAULT_PLANNER_OPTIONS
from companion.planner._search import Candidate
from companion.planner._shooting import plan_transfer
from companion.planner._stages import (
    PlanContext,
    build_and_check,
    direction_searches,
    distance_search,
    holdable_directions,
    least_flight_time_s,
    time_plans,
    warm_paths,
)
from companion.planner._strategy import STRATEGIES
from companion.planner.scenarios import random_scenarios

OPT = DEFAULT_PLANNER_OPTIONS


def time_context(sc: Scenario) -> PlanContext:
    directions, why = holdable_directions(sc)
    assert directions, why
    ctx = PlanContext(
        scenario=sc,
        options=OPT,
        cost="time",
        directions=directions,
        lower_bound_m=lower_bound_m(sc, directions),
        budget=Budget(OPT.outer_iter_budget),
    )
    ctx.warm = warm_paths(ctx, ctx.turn_radius_m)
    return ctx


def distance_candidates(ctx: PlanContext) -> list[Candidate]:
    return direction_searches(ctx, distance_search, STRATEGIES["time"].dominated)


def random_time_scenario(seed: int, index: int) -> Scenario:
    return random_scenarios(index + 1, seed=seed, cost="time")[index]


def test_the_least_flight_time_is_the_one_the_plan_is_reported_against() -> None:
    sc = random_time_scenario(1, 145)
    plan = plan_transfer(sc)
    assert plan.lower_bound_s == pytest.approx(least_flight_time_s(time_context(sc)), rel=1e-12)


def _time_solves(monkeypatch: pytest.MonkeyPatch, ctx: PlanContext) -> tuple[list[Candidate], list[tuple[float, bool]]]:
    """``time_plans``' candidates and its inner solves in order: (final time, feasible)."""
    shortest = distance_candidates(ctx)
    solved: list[tuple[float, bool]] = []
    solve = inner.InnerProblem.solve

    def recording(self: inner.InnerProblem, x0: inner.FloatArray, **kw: object) -> inner.InnerResult:
        res = solve(self, x0, **kw)  # type: ignore[arg-type]
        solved.append((self.T, self.max_violation(res.x) <= OPT.feas_tol))
        return res

    monkeypatch.setattr(inner.InnerProblem, "solve", recording)
    return time_plans(ctx, shortest), solved


def test_the_time_search_solves_no_final_time_below_the_least_flight_time(monkeypatch: pytest.MonkeyPatch) -> None:
    # random-1-145: its time plan is within 1 % of the bound, so a 1 % step down from it would be below the bound
    sc = random_time_scenario(1, 145)
    ctx = time_context(sc)
    quick, solved = _time_solves(monkeypatch, ctx)
    t_lower_s = least_flight_time_s(ctx)
    assert solved and min(t for t, _ in solved) >= t_lower_s * (1 + OPT.time_bound_margin)
    built = build_and_check(quick, sc)
    assert built and all(b.problems == [] for b in built)
    best_s = min(b.duration_s for b in built)
    assert t_lower_s <= best_s < t_lower_s / (1 - OPT.time_rel_tol)  # the next step was below the bound


@pytest.mark.parametrize(("seed", "index"), [(1, 5), (1, 161), (3, 12)])
def test_the_time_search_never_solves_at_or_below_a_final_time_that_failed(
    monkeypatch: pytest.MonkeyPatch, seed: int, index: int
) -> None:
    # random-1-5: the first profile solve fails, the second succeeds and the steps down reach the first's final
    # time; random-1-161: both fail and the bisection fails too; random-3-12: like random-1-5, on a longer grid
    ctx = time_context(random_time_scenario(seed, index))
    quick, solved = _time_solves(monkeypatch, ctx)
    assert quick and any(not ok for _, ok in solved)
    for i, (t_s, _) in enumerate(solved):
        assert all(t_s > failed_s for failed_s, ok in solved[:i] if not ok)


@pytest.mark.parametrize(("seed", "index"), [(1, 7), (1, 25), (1, 161), (3, 116), (3, 159)])
def test_the_time_plan_is_never_slower_than_the_distance_plan(seed: int, index: int) -> None:
    # plans whose time search falls back on the distance plan: both first profile solves fail and it bisects
    # from the distance plan (1-25, 1-161, 3-159), or whose distance plan is its tie-break's quicker final time
    # (3-116); random-1-7: when the distance search changed, its time plan was 78.4 s against 69.8 s before
    sc = random_time_scenario(seed, index)
    dist = plan_transfer(dataclasses.replace(sc, cost="distance"))
    fast = plan_transfer(sc)
    assert fast.status in ("optimal", "feasible") and dist.duration_s is not None and fast.duration_s is not None
    assert fast.duration_s <= dist.duration_s + 1e-9
    assert fast.lower_bound_s is not None and fast.lower_bound_s <= fast.duration_s


def test_random_1_7s_time_plan_stays_near_the_least_flight_time() -> None:
    # 6.3 % above the least flight time (the quickest profile along the distance plan's path, 2 % slower): 19.5 %
    # when its first profile solve failed and the bisection found nothing quicker than 78 s
    plan = plan_transfer(random_time_scenario(1, 7))
    assert plan.gap is not None and plan.gap <= 0.10
