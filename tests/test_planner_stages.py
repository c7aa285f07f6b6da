"""The shooting planner's stages one by one, its per-cost strategies, its budget and the quickest fixed-path profile.

Expected values are hand-computed (speed profiles of constant acceleration, turn radii) or come from the
scenarios' construction; the searches are judged by the independent check and the analytic bound, never by
numbers read back from the stage under test.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from companion.dynamics import VehicleLimits
from companion.planner import PlanSamples, Scenario, StartState, TargetCircle, _stages
from companion.planner._bound import lower_bound_m, min_time_s
from companion.planner._budget import Budget
from companion.planner._fixed_path import fixed_path_profile
from companion.planner._options import DEFAULT_PLANNER_OPTIONS
from companion.planner._search import Candidate, candidate_samples, solver_limits
from companion.planner._stages import (
    PlanContext,
    build_and_check,
    direction_searches,
    distance_search,
    finer_grid_refinement,
    holdable_directions,
    other_word_searches,
    select,
    speed_search,
    time_plans,
    warm_paths,
)
from companion.planner._strategy import STRATEGIES
from companion.planner._warmstart import _accelerate_within, _brake_in_time
from companion.planner.scenarios import random_scenarios, thesis_scenario

OPT = DEFAULT_PLANNER_OPTIONS


def context(sc: Scenario, *, cost: str = "distance", iterations: int = OPT.outer_iter_budget) -> PlanContext:
    directions, why = holdable_directions(sc)
    assert directions, why
    ctx = PlanContext(
        scenario=sc,
        options=OPT,
        cost=cost,  # type: ignore[arg-type]
        directions=directions,
        lower_bound_m=lower_bound_m(sc, directions),
        budget=Budget(iterations),
    )
    ctx.warm = warm_paths(ctx, ctx.turn_radius_m)
    return ctx


def shortest_candidates(ctx: PlanContext) -> list[Candidate]:
    return direction_searches(ctx, distance_search, STRATEGIES["distance"].dominated)


# ---- the budget --------------------------------------------------------------------------------------------------
def test_the_budget_is_exhausted_by_iterations_or_by_its_deadline() -> None:
    b = Budget(10)
    assert not b.exhausted
    b.spend(9)
    assert not b.exhausted
    b.spend(1)
    assert b.exhausted
    assert Budget(100, deadline=0.0).exhausted  # perf_counter() is past 0 s
    own = Budget(100, deadline=0.0).own(5)
    assert own.iterations == 5 and own.exhausted


# ---- stage 1: directions -------------------------------------------------------------------------------------------
def test_holdable_directions_drop_the_side_the_lateral_box_cannot_hold() -> None:
    lim = VehicleLimits(
        v_min_mps=13.0, v_max_mps=26.0, accel_body_x_mps2=(-2.0, 2.0), accel_body_y_mps2=(-1.5, 2.0), r_min_m=100.0
    )
    # ccw turns left (body -y): 13^2 / 1.5 = 112.7 m > 105 m; cw: max(100, 13^2 / 2 = 84.5) = 100 m <= 105 m
    sc = Scenario(
        start=StartState(north_m=0.0, east_m=0.0, v_north_mps=13.0, v_east_mps=0.0),
        circle=TargetCircle(north_m=400.0, east_m=0.0, radius_m=105.0, direction="either"),
        limits=lim,
    )
    assert holdable_directions(sc) == (["cw"], "")
    ccw = dataclasses.replace(sc, circle=dataclasses.replace(sc.circle, direction="ccw"))
    directions, why = holdable_directions(ccw)
    assert directions == [] and "ccw" in why and "112.667 m" in why


# ---- stage 2: warm paths -------------------------------------------------------------------------------------------
def test_warm_paths_are_one_per_asked_direction_or_both_when_close() -> None:
    sc = thesis_scenario(-30)  # "either"
    ctx = context(sc)
    paths = warm_paths(ctx, ctx.turn_radius_m)
    assert [p.length_m for p in paths] == sorted(p.length_m for p in paths)
    assert paths[0].length_m == pytest.approx(ctx.lower_bound_m)  # the bound is the shortest warm path
    if len(paths) == 2:
        assert paths[1].length_m <= paths[0].length_m * (1 + OPT.both_directions_within) + 1.0
    one = dataclasses.replace(sc, circle=dataclasses.replace(sc.circle, direction="cw"))
    (path,) = warm_paths(context(one), ctx.turn_radius_m)
    assert path.arrival_direction == "cw"


# ---- stage 3: direction searches ------------------------------------------------------------------------------------
def test_direction_searches_find_the_thesis_plan_and_stop_on_an_exhausted_budget() -> None:
    sc = thesis_scenario(-45)
    ctx = context(sc)
    found = shortest_candidates(ctx)
    assert found and all(c.feasible for c in found)
    best = min(found, key=lambda c: c.result.cost)
    assert best.result.cost <= ctx.lower_bound_m * 1.005  # the thesis' set is certified within 0.5 %
    assert ctx.budget.iterations < OPT.outer_iter_budget  # it spent from the plan's budget
    assert shortest_candidates(context(sc, iterations=0)) == []


def test_a_speed_search_flies_slower_than_the_distance_search() -> None:
    sc = thesis_scenario(-90, "speed")
    ctx = context(sc, cost="speed")
    slow = direction_searches(ctx, speed_search, STRATEGIES["speed"].dominated)
    quick = shortest_candidates(context(thesis_scenario(-90)))
    assert slow and quick
    assert min(c.result.t_f_s for c in slow) > min(c.result.t_f_s for c in quick)


def test_a_box_tighter_on_one_side_warm_starts_from_a_path_it_can_fly() -> None:
    # random-3-83: at v_min the box turns it no tighter than 161 m to the left and 272 m to the right. The
    # symmetric warm path turned right at 161 m, which it cannot fly at any speed, and ten solves from it came out
    # infeasible; from the per-side path the first solve is a certified plan
    sc = random_scenarios(84, seed=3)[83]
    lim = sc.limits
    ctx = context(sc)
    for db in ctx.warm:
        _, _, kappa = db.path.sample(np.linspace(0.0, db.length_m, 500))
        assert kappa.max() <= (1 + 1e-9) / lim.turn_radius_for_m("cw")
        assert -kappa.min() <= (1 + 1e-9) / lim.turn_radius_for_m("ccw")
    best = min(shortest_candidates(ctx), key=lambda c: c.result.cost)
    assert all(p.feasible for p in best.outer)
    assert best.result.cost <= ctx.lower_bound_m * (1 + OPT.certify_rel)


def test_other_word_searches_run_only_far_above_the_bound() -> None:
    certified = context(thesis_scenario(-45))
    assert other_word_searches(certified, shortest_candidates(certified)) == []
    # random-3-141 starts at 1.9x v_min and its shortest word's plan is 5.8 % above the bound: the stage searches
    # one other word (other_words_max), one that first turns the other way, and returns its feasible plans
    sc = random_scenarios(142, seed=3)[141]
    ctx = context(sc)
    first = shortest_candidates(ctx)
    assert min(c.result.cost for c in first) > ctx.lower_bound_m * (1 + OPT.other_words_above)
    more = other_word_searches(ctx, first)
    assert more and all(c.feasible for c in more)
    first_turns = {_stages._first_turn(db) for db in ctx.warm}
    assert {c.warm is not None and _stages._first_turn(c.warm) for c in more}.isdisjoint(first_turns)
    assert len({id(c.warm) for c in more}) <= OPT.other_words_max


# ---- stage 4: refinement and time plans -----------------------------------------------------------------------------
def test_finer_grid_refinement_halves_the_steps_of_a_short_uncertified_plan() -> None:
    sc = random_scenarios(121, seed=1)[120]  # a 30 s transfer: 2 s steps are too coarse to follow the bound
    ctx = context(sc)
    coarse = shortest_candidates(ctx)
    (fine,) = finer_grid_refinement(ctx, coarse)
    best = min(coarse, key=lambda c: c.result.cost)
    assert fine.refined_from_steps in {c.problem.N for c in coarse}
    assert 2 * fine.refined_from_steps == fine.problem.N
    assert fine.result.cost < best.result.cost
    certified = context(thesis_scenario(-45))
    assert finer_grid_refinement(certified, shortest_candidates(certified)) == []


def test_a_refinement_from_a_plan_just_outside_the_finer_grids_limits_is_feasible() -> None:
    # random-3-165: the split plan violates the new midpoint samples' rows by 0.25 %, rows outside the solve's
    # working set; SLSQP, blind to them, used to walk far outside (a violation of 10) and both refinements failed.
    # Stopped at the first such iterate and resumed with the row, the refinement is certified (within 0.5 %).
    sc = random_scenarios(166, seed=3)[165]
    ctx = context(sc)
    coarse = shortest_candidates(ctx)
    assert min(c.result.cost for c in coarse) > ctx.lower_bound_m * (1 + OPT.certify_rel)
    (fine,) = finer_grid_refinement(ctx, coarse)
    (built,) = build_and_check([fine], sc)
    assert not built.problems
    assert built.length_m <= ctx.lower_bound_m * (1 + OPT.certify_rel)


@pytest.mark.parametrize("exit_deg", [-60, 0])
def test_time_plans_are_quicker_than_the_distance_plan_and_never_beat_the_bound(exit_deg: int) -> None:
    sc = thesis_scenario(exit_deg, "time")
    ctx = context(sc, cost="time")
    shortest = shortest_candidates(ctx)
    quick = time_plans(ctx, shortest)
    assert quick
    slowest_allowed = min(c.result.t_f_s for c in shortest)
    fastest_possible = min_time_s(
        ctx.lower_bound_m, sc.start.speed_mps, sc.limits.v_max_mps, sc.limits.accel_body_x_mps2[1]
    )
    for built in build_and_check(quick, sc):
        assert built.problems == []
        assert fastest_possible <= built.duration_s < slowest_allowed
    exhausted = context(sc, cost="time")
    exhausted.budget.spend(exhausted.budget.iterations)
    assert time_plans(exhausted, shortest) == []


# ---- stage 5: build, check, select -----------------------------------------------------------------------------------
def test_select_skips_a_plan_the_check_rejects_and_orders_by_the_costs_key() -> None:
    sc = thesis_scenario(0, "time")
    ctx = context(sc, cost="time")
    shortest = shortest_candidates(ctx)
    candidates = time_plans(ctx, shortest) + shortest
    built = build_and_check(candidates, sc)
    assert all(b.problems == [] for b in built)
    quickest = select(built, STRATEGIES["time"].key)
    shortest_built = select(built, STRATEGIES["distance"].key)
    assert quickest is not None and shortest_built is not None
    assert quickest.duration_s == min(b.duration_s for b in built)
    assert round(shortest_built.length_m, 1) == min(round(b.length_m, 1) for b in built)
    # break the quickest plan: the check rejects it and select falls back to the next one
    broken = dataclasses.replace(quickest, problems=["dynamics: zero-order-hold mismatch"])
    rest = [broken] + [b for b in built if b is not quickest]
    again = select(rest, STRATEGIES["time"].key)
    assert again is not None and again is not broken and again.duration_s >= quickest.duration_s
    assert select([broken], STRATEGIES["time"].key) is None


def test_every_cost_has_one_strategy() -> None:
    assert set(STRATEGIES) == {"distance", "time", "speed"}
    assert all(s.cost == name for name, s in STRATEGIES.items())


# ---- the quickest profile along a fixed path --------------------------------------------------------------------------
def _straight_samples(v0_mps: float, n: int, h_s: float) -> PlanSamples:
    t = np.arange(n + 1) * h_s
    pos = np.stack([v0_mps * t, np.zeros_like(t)], axis=1)
    vel = np.tile([v0_mps, 0.0], (n + 1, 1))
    return PlanSamples.from_arrays(t, pos, vel, np.zeros((n + 1, 2)))


def _limits(**kw: float) -> VehicleLimits:
    base = dict(v_min_mps=10.0, v_max_mps=30.0, r_min_m=50.0)
    base.update(kw)
    return VehicleLimits(accel_body_x_mps2=(-3.0, 2.0), accel_body_y_mps2=(-2.0, 4.0), **base)


def test_the_quickest_profile_on_a_straight_accelerates_at_the_limit_to_v_max() -> None:
    # 1000 m straight from 10 m/s, a_x up to 2 m/s^2, v_max 30: 10 s to reach 30 m/s over 200 m, then 800 m at
    # 30 m/s, 26.67 s; the end may be flown at any speed (a huge circle): 36.67 s in all (min_time_s's formula)
    lim = solver_limits(_limits(), 0.0)
    prof = fixed_path_profile(_straight_samples(10.0, 50, 2.0), lim, radius_m=1e9, direction="cw")
    assert prof.duration_s == pytest.approx(10.0 + 800.0 / 30.0, rel=1e-3)
    assert prof.duration_s == pytest.approx(min_time_s(1000.0, 10.0, 30.0, 2.0), rel=1e-3)
    assert prof.speed_mps.max() == pytest.approx(30.0)


def test_the_quickest_profile_brakes_into_the_orbits_speed() -> None:
    # the same straight ending on a circle of 100 m held clockwise (right, a_y 4): v_end^2 <= 4 * 100, v_end 20;
    # braking at 3 m/s^2 from 30 to 20 m/s takes (900 - 400) / 6 = 83.3 m and 3.33 s
    lim = solver_limits(_limits(), 0.0)
    prof = fixed_path_profile(_straight_samples(10.0, 50, 2.0), lim, radius_m=100.0, direction="cw")
    assert prof.speed_mps[-1] == pytest.approx(20.0)
    expected = 10.0 + (1000.0 - 200.0 - 250.0 / 3.0) / 30.0 + 10.0 / 3.0
    assert prof.duration_s == pytest.approx(expected, rel=1e-3)
    ccw = fixed_path_profile(_straight_samples(10.0, 50, 2.0), lim, radius_m=100.0, direction="ccw")
    assert ccw.speed_mps[-1] == pytest.approx(math.sqrt(2.0 * 100.0))  # left: a_y 2


def test_the_quickest_profile_on_a_turn_keeps_the_lateral_limit_of_its_side() -> None:
    # a circle of radius 200 m flown at 12 m/s: a right turn may go up to sqrt(4 * 200) = 28.3 m/s, a left one
    # sqrt(2 * 200) = 20 m/s
    r, v, n, h = 200.0, 12.0, 120, 0.5
    for sign, cap in ((1.0, math.sqrt(4.0 * r)), (-1.0, math.sqrt(2.0 * r))):
        th = sign * v / r * np.arange(n + 1) * h  # heading from north, cw positive
        vel = v * np.stack([np.cos(th), np.sin(th)], axis=1)
        acc = (v * v / r) * np.stack([-np.sin(th), np.cos(th)], axis=1) * sign
        pos = np.cumsum(np.vstack([[0.0, 0.0], vel[:-1] * h]), axis=0)  # positions are not used for the speeds
        smp = PlanSamples.from_arrays(np.arange(n + 1) * h, pos, vel, acc)
        prof = fixed_path_profile(smp, solver_limits(_limits(), 0.0), radius_m=1e9, direction="cw")
        assert prof.speed_mps.max() == pytest.approx(cap, rel=2e-3)
        assert np.all(prof.speed_mps <= cap * (1 + 2e-3))


def test_a_blend_of_the_plans_own_and_the_quickest_profile_takes_the_asked_time() -> None:
    # the straight of the tests above flown at 10 m/s (100 s for 1000 m); the quickest profile takes 36.67 s. A
    # blend lasting 60 s: on the same path, from the same start speed, between the two profiles at every point
    lim = solver_limits(_limits(), 0.0)
    prof = fixed_path_profile(_straight_samples(10.0, 50, 2.0), lim, radius_m=1e9, direction="cw")
    pos, vel = prof.sample_between(60.0, 30) or (None, None)
    assert pos is not None and vel is not None
    assert pos[0] == pytest.approx([0.0, 0.0]) and pos[-1] == pytest.approx([1000.0, 0.0], abs=1e-6)
    assert np.allclose(pos[:, 1], 0.0) and np.allclose(vel[:, 1], 0.0)
    speed = vel[:, 0]
    assert speed[0] == pytest.approx(10.0)
    assert np.all(speed >= 10.0 - 1e-9) and np.all(speed <= 30.0 + 1e-9)
    # 60 s over 30 steps of 2 s: the positions advance by the blended speeds (trapezoids, 1 % for the sampling)
    flown = np.sum(0.5 * (speed[1:] + speed[:-1]) * 2.0)
    assert flown == pytest.approx(1000.0, rel=1e-2)
    assert prof.sample_between(30.0, 30) is None  # quicker than the quickest profile
    assert prof.sample_between(101.0, 30) is None  # slower than the plan itself


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_running_minimum_passes_equal_their_loops(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 50
    cap2 = rng.uniform(50.0, 900.0, n + 1)
    gain = rng.uniform(0.0, 30.0, n)
    w = np.empty(n + 1)
    w[0] = 100.0
    for i in range(n):
        w[i + 1] = min(cap2[i + 1], w[i] + gain[i])
    assert _accelerate_within(100.0, cap2, gain) == pytest.approx(w, rel=1e-12)
    back = w.copy()
    for i in range(n - 1, 0, -1):
        back[i] = min(back[i], back[i + 1] + gain[i])
    assert _brake_in_time(w, gain) == pytest.approx(back, rel=1e-12)


def test_time_plans_from_a_candidate_reuse_its_own_samples() -> None:
    # the profile starts where the distance plan starts and never flies slower than it anywhere
    sc = thesis_scenario(-30, "time")
    ctx = context(sc, cost="time")
    cand = min(shortest_candidates(ctx), key=lambda c: c.result.cost)
    smp = candidate_samples(cand, sc)
    prof = fixed_path_profile(smp, solver_limits(sc.limits, OPT.margin), sc.circle.radius_m, cand.direction)
    assert prof.pos_ne[0] == pytest.approx(smp.position_ne[0])
    assert prof.pos_ne[-1] == pytest.approx(smp.position_ne[-1])
    assert prof.duration_s <= cand.result.t_f_s
    speeds = np.hypot(smp.v_north_mps, smp.v_east_mps)
    at_samples = prof.speed_mps[::16]  # 16 dense points a step: every 16th is a sample of the plan
    assert len(at_samples) == len(speeds)
    assert np.all(at_samples >= speeds * (1 - 1e-3))


def test_a_plan_does_not_depend_on_how_long_its_solves_take(monkeypatch: pytest.MonkeyPatch) -> None:
    # the study's CSV must be byte-identical under any load: with no wall-clock budget, a clock that runs 10 s
    # per reading (a very slow machine) must give the same plan, bit for bit
    import time

    from companion.planner import plan_transfer

    sc = dataclasses.replace(random_scenarios(8, seed=1)[7], cost="time")
    quick = plan_transfer(sc)
    from companion.planner import _budget

    clock = iter(range(0, 10**9, 10))
    reads: list[float] = []

    def fake() -> float:
        reads.append(float(next(clock)))
        return reads[-1]

    # the solve time reads time.perf_counter, the deadline _budget's clock: both run 10 s per reading
    monkeypatch.setattr(time, "perf_counter", fake)
    monkeypatch.setattr(_budget, "_clock", fake)
    slow = plan_transfer(sc)
    assert slow.solve_time_ms >= 1e4 and len(reads) > 2  # the fake clock was read, by the deadline checks too
    assert quick.samples is not None and slow.samples is not None
    assert (slow.duration_s, slow.length_m) == (quick.duration_s, quick.length_m)
    assert np.array_equal(slow.samples.a_north_mps2, quick.samples.a_north_mps2)
    assert np.array_equal(slow.samples.a_east_mps2, quick.samples.a_east_mps2)


@pytest.mark.parametrize(("seed", "index", "within_rel"), [(1, 22, OPT.certify_rel), (3, 8, OPT.refine_enough_rel)])
def test_finer_grid_refinement_stops_once_a_refined_plan_is_close_enough(
    monkeypatch: pytest.MonkeyPatch, seed: int, index: int, within_rel: float
) -> None:
    # random-1-22 and random-3-8: both best coarse candidates are 0.5-3 % above the bound on a short grid; the
    # first one refined is within 0.5 % (1-22) or within 1 % but not 0.5 % (3-8) of it, so the second (which could
    # win at most that, and in 3-8 came out at 1.17 % when it was solved) is not (random-1-85 was such a case until
    # the search's working-set stop found it a better coarse plan)
    sc = random_scenarios(index + 1, seed=seed)[index]
    ctx = context(sc)
    coarse = shortest_candidates(ctx)
    eligible = [
        c
        for c in sorted(coarse, key=lambda c: c.result.cost)[:2]
        if OPT.certify_rel < c.result.cost / ctx.lower_bound_m - 1 <= OPT.refine_max_gap
        and OPT.refine_below_steps > c.problem.N
    ]
    assert len(eligible) == 2  # the case needs two candidates to refine
    calls: list[int] = []
    real = _stages._split_and_polish

    def counted(*args: object, **kwargs: object) -> object:
        calls.append(1)
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(_stages, "_split_and_polish", counted)
    (fine,) = finer_grid_refinement(ctx, coarse)
    assert fine.result.cost <= ctx.lower_bound_m * (1 + within_rel)
    assert len(calls) == 1
