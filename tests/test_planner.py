"""The shooting planner against the thesis, the analytic bound and its own invariants."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from planner_helpers import scenarios

from companion.planner import Plan, Scenario, StartState, TargetCircle, plan_transfer
from companion.planner.check import arrival_errors, check_samples
from companion.planner.scenarios import THESIS_EXIT_ANGLES_DEG, random_scenarios, thesis_reference, thesis_scenario


def assert_sound(plan: Plan, sc: Scenario) -> None:
    assert plan.ok, plan.message
    assert plan.samples is not None
    assert check_samples(plan.samples, sc) == []
    smp = plan.samples
    assert (smp.north_m[0], smp.east_m[0], smp.v_north_mps[0], smp.v_east_mps[0]) == pytest.approx(
        (sc.start.north_m, sc.start.east_m, sc.start.v_north_mps, sc.start.v_east_mps)
    )
    radius_err, tangent_err, direction = arrival_errors(smp, sc)
    assert radius_err <= 0.5
    assert tangent_err <= 0.5
    assert direction == plan.arrival_direction
    if sc.circle.direction != "either":
        assert direction == sc.circle.direction
    assert float(np.max(np.diff(smp.t_s))) <= 2.0 + 1e-9


@pytest.fixture(scope="module")
def thesis_plans() -> dict[int, tuple[Scenario, Plan]]:
    out = {}
    for a in THESIS_EXIT_ANGLES_DEG:
        sc = thesis_scenario(a)
        out[a] = (sc, plan_transfer(sc))
    return out


@pytest.mark.parametrize("exit_deg", THESIS_EXIT_ANGLES_DEG)
def test_thesis_distance_plans(thesis_plans: dict[int, tuple[Scenario, Plan]], exit_deg: int) -> None:
    sc, plan = thesis_plans[exit_deg]
    assert_sound(plan, sc)
    assert plan.status == "optimal"
    ref = thesis_reference()
    bound = ref["continuous_lower_bound_m"]["values"][str(exit_deg)]
    thesis_cost = ref["table_4_1_shooting_cost_m"][str(exit_deg)]
    assert plan.lower_bound_m == pytest.approx(bound, abs=0.06)
    assert abs(plan.gap) <= 0.005  # type: ignore[arg-type]
    assert plan.length_m == pytest.approx(thesis_cost, rel=0.02)
    assert plan.cost == pytest.approx(plan.length_m)
    # the plan's outer search is reported (the thesis' Figure 3.19)
    assert any(p.feasible for p in plan.outer_search)


def test_random_scenarios_within_one_percent_of_the_bound() -> None:
    for sc in random_scenarios(6, seed=7):
        plan = plan_transfer(sc)
        assert_sound(plan, sc)
        assert plan.gap is not None and -0.01 <= plan.gap <= 0.01, (sc.id, plan.gap)


def test_short_uncertified_transfer_is_solved_again_on_a_finer_grid() -> None:
    from companion.planner import PlannerOptions

    sc = random_scenarios(121, seed=1)[120]  # a 30 s transfer: 2 s steps are too coarse to follow the bound
    coarse = plan_transfer(sc, options=PlannerOptions(refine_below_steps=0))
    assert coarse.ok and coarse.gap is not None and coarse.gap > 0.005  # not certified
    plan = plan_transfer(sc)
    assert_sound(plan, sc)
    assert plan.samples is not None and coarse.samples is not None
    refined = re.search(r"grid of (\d+) steps \(refined from (\d+)\)", plan.message)
    assert refined is not None, plan.message
    assert int(refined[1]) == plan.samples.n_steps == 2 * int(refined[2])
    assert plan.length_m is not None and coarse.length_m is not None and plan.length_m < coarse.length_m
    assert plan.gap is not None and plan.gap <= 0.005 and "certified" in plan.message


# Lengths an independent solver found for these scenarios: IPOPT (CasADi 3.8) on the same zero-order-hold grid
# with free t_f, from our plan and from four random starts, the limits held at each step's start, middle and
# end (no wider between samples than ours).
IPOPT_LENGTH_M = {151: 230.99, 56: 931.17}


def test_a_fast_start_that_cannot_fly_the_shortest_word_is_planned_as_short_as_an_independent_solver() -> None:
    # starts at 1.8x v_min: the LRL bound (1198 m) needs a tight first left turn. The RSL word is 1204 m on paper
    # and IPOPT finds 1219 m along it (random starts, same grid). From the LRL word alone the plan was 1393 m, and
    # the search from other Dubins words (other_word_searches) found the RSL plan; since the inner solve resumes
    # with a row as soon as it leaves the feasible set by it, the LRL word's own search gets there too.
    from companion.planner import PlannerOptions

    sc = random_scenarios(107, seed=3)[106]
    for options in (PlannerOptions(), PlannerOptions(other_words_max=0)):
        plan = plan_transfer(sc, options=options)
        assert_sound(plan, sc)
        assert plan.length_m is not None and plan.length_m < 1219.0 * 1.02, plan.length_m


@pytest.mark.parametrize("index", sorted(IPOPT_LENGTH_M))
def test_the_outer_search_finds_what_an_independent_solver_finds(index: int) -> None:
    # 151 starts at 1.7x v_min: the shortest plan brakes less and turns sooner than the warm start, at a final
    # time whose solves from the warm start come out infeasible (found by walking down from a feasible one).
    # 56 turns for 36 s at v_min: the walk's 10 % steps in t_f straddle the minimum (found by a golden probe).
    sc = random_scenarios(index + 1, seed=1)[index]
    plan = plan_transfer(sc)
    assert_sound(plan, sc)
    assert plan.length_m is not None and plan.length_m <= IPOPT_LENGTH_M[index] * 1.001, plan.length_m


def test_refinement_tries_the_coarse_grids_best_final_time_too() -> None:
    # on 17 steps the outer search's best t_f is 35.2 s (748 m); on 34 steps the one before it, 33.9 s, is best
    sc = random_scenarios(23, seed=1)[22]
    plan = plan_transfer(sc)
    assert_sound(plan, sc)
    assert plan.gap is not None and plan.gap <= 0.005 and "certified" in plan.message


def test_an_uncertified_plan_says_why_when_the_start_speed_makes_the_bound_loose() -> None:
    sc = random_scenarios(152, seed=1)[151]  # starts at 1.7x v_min, on a short transfer
    plan = plan_transfer(sc)
    assert_sound(plan, sc)
    assert plan.gap is not None and plan.gap > 0.005
    assert "above the lower bound" in plan.message and "not tight here" in plan.message
    assert f"{sc.start.speed_mps:.1f} m/s" in plan.message
    certified = plan_transfer(thesis_scenario(-45))  # starts at v_min: nothing to explain
    assert "certified within" in certified.message and "not tight" not in certified.message


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios())
def test_every_plan_obeys_dynamics_limits_and_arrival(sc: Scenario) -> None:
    plan = plan_transfer(sc)
    assert plan.status in ("optimal", "feasible", "infeasible")
    if plan.status == "infeasible":
        assert plan.samples is None and plan.message
        return
    assert_sound(plan, sc)
    assert plan.gap is not None and plan.gap >= -0.01


def test_asymmetric_lateral_box_bound_uses_the_easier_side() -> None:
    # right turns (cw, body +y) are tighter than left ones: the bound must use the tighter radius
    from companion.dynamics import VehicleLimits

    lim = VehicleLimits(
        v_min_mps=13.0, v_max_mps=26.0, accel_body_x_mps2=(-2.0, 2.0), accel_body_y_mps2=(-1.5, 2.0), r_min_m=100.0
    )
    assert lim.bound_turn_radius_m == pytest.approx(100.0)
    assert lim.turn_radius_for_m("ccw") == pytest.approx(13.0**2 / 1.5)
    sc = Scenario(
        start=StartState(north_m=0.0, east_m=0.0, v_north_mps=13.0, v_east_mps=0.0),
        circle=TargetCircle(north_m=338.0, east_m=0.0, radius_m=169.0, direction="ccw"),
        limits=lim,
    )
    plan = plan_transfer(sc)
    assert_sound(plan, sc)
    assert plan.gap is not None and plan.gap >= -0.01
    tight = dataclasses.replace(sc, circle=dataclasses.replace(sc.circle, radius_m=105.0))
    refused = plan_transfer(tight)
    assert refused.status == "infeasible" and "ccw" in refused.message
    assert (
        plan_transfer(
            dataclasses.replace(tight, circle=dataclasses.replace(tight.circle, direction="either"))
        ).arrival_direction
        == "cw"
    )


def test_looping_transfer_is_found() -> None:
    # on the circle, tangent, but the wrong way round: must loop to reverse direction
    lim = thesis_scenario(0).limits
    sc = Scenario(
        start=StartState(north_m=0.0, east_m=1000.0, v_north_mps=20.0, v_east_mps=0.0),  # west point heading north: cw
        circle=TargetCircle(north_m=0.0, east_m=1500.0, radius_m=500.0, direction="ccw"),
        limits=lim,
    )
    plan = plan_transfer(sc)
    assert_sound(plan, sc)
    assert plan.length_m is not None and plan.length_m > math.pi * 500.0
    assert abs(plan.gap) <= 0.01  # type: ignore[arg-type]


def test_touching_circles_reach_the_bound() -> None:
    # the analytic path is a half circle of exactly r_min that just touches the target circle
    lim = thesis_scenario(0).limits
    sc = Scenario(
        start=StartState(north_m=0.0, east_m=0.0, v_north_mps=20.0, v_east_mps=0.0),
        circle=TargetCircle(north_m=0.0, east_m=1500.0, radius_m=500.0, direction="ccw"),
        limits=lim,
    )
    plan = plan_transfer(sc)
    assert_sound(plan, sc)
    assert plan.lower_bound_m == pytest.approx(math.pi * 500.0)
    assert abs(plan.gap) <= 0.005  # type: ignore[arg-type]


@pytest.mark.parametrize("exit_deg", [-60, 0, 45])
def test_time_plan_never_slower_than_distance_plan(
    thesis_plans: dict[int, tuple[Scenario, Plan]], exit_deg: int
) -> None:
    sc, dist = thesis_plans[exit_deg]
    fast = plan_transfer(dataclasses.replace(sc, cost="time"))
    assert_sound(fast, sc)
    assert fast.cost_kind == "time"
    assert fast.duration_s is not None and dist.duration_s is not None
    assert fast.duration_s <= dist.duration_s + 1e-9
    assert fast.cost == pytest.approx(fast.duration_s)


@pytest.mark.parametrize(("seed", "index", "budget"), [(3, 106, 800), (3, 106, 350), (1, 151, 800)])
def test_time_plan_never_slower_than_distance_plan_when_the_searches_differ(seed: int, index: int, budget: int) -> None:
    # 106: the shortest plan comes from a second word's search, which a tight budget must not starve in the
    # time run (whose time searches spend more); 151: from a walk down in t_f
    from companion.planner import PlannerOptions

    sc = random_scenarios(index + 1, seed=seed)[index]
    options = PlannerOptions(outer_iter_budget=budget)
    dist = plan_transfer(sc, options=options)
    fast = plan_transfer(dataclasses.replace(sc, cost="time"), options=options)
    assert_sound(fast, sc)
    assert fast.duration_s is not None and dist.duration_s is not None
    assert fast.duration_s <= dist.duration_s + 1e-9


@pytest.mark.parametrize("exit_deg", [-90, -45])
def test_speed_plan_flies_at_v_min(exit_deg: int) -> None:
    sc = thesis_scenario(exit_deg, "speed")
    plan = plan_transfer(sc)
    assert_sound(plan, sc)
    assert plan.samples is not None
    speed = np.hypot(plan.samples.v_north_mps, plan.samples.v_east_mps)
    v_min = sc.limits.v_min_mps
    # the thesis' Section 3.4.3.3 finding: the speed-squared cost keeps the vehicle at v_min
    assert float(np.median(speed)) <= v_min * 1.01
    assert float(np.mean(speed <= v_min * 1.02)) >= 0.9
    dist = plan_transfer(thesis_scenario(exit_deg))
    assert plan.duration_s > dist.duration_s  # type: ignore[operator]


def test_check_catches_a_broken_plan(thesis_plans: dict[int, tuple[Scenario, Plan]]) -> None:
    sc, plan = thesis_plans[-30]
    smp = plan.samples
    assert smp is not None
    a = smp.a_east_mps2.copy()
    a[3] += 5.0
    broken = dataclasses.replace(smp, a_east_mps2=a)
    problems = check_samples(broken, sc)
    assert any("dynamics" in p for p in problems)
    assert any("acceleration" in p for p in problems)
    wrong_way = dataclasses.replace(
        sc, circle=dataclasses.replace(sc.circle, direction="ccw" if plan.arrival_direction == "cw" else "cw")
    )
    assert any("arrives" in p for p in check_samples(smp, wrong_way))
    moved = dataclasses.replace(sc, circle=dataclasses.replace(sc.circle, radius_m=sc.circle.radius_m + 2.0))
    assert any("off the circle" in p for p in check_samples(smp, moved))


def test_time_budget_bounds_the_solve() -> None:
    import time

    from companion.planner import PlannerOptions

    # the longest thesis transfer (119 s, N ~ 60); random-1-72, a 150-step one, is now refused by validation
    # (MAX_TRANSFER_S). Warm up first: the first plan imports scipy, which under load takes seconds
    plan_transfer(thesis_scenario(-30))
    sc = thesis_scenario(60)
    t0 = time.perf_counter()
    plan = plan_transfer(sc, options=PlannerOptions(time_budget_s=0.05))
    assert time.perf_counter() - t0 < 0.05 + 2.0  # one SLSQP iteration past the deadline at most
    if not plan.ok:
        assert plan.status == "infeasible" and "budget" in plan.message
    else:
        assert_sound(plan, sc)


@pytest.mark.parametrize(
    ("ay_box", "start_speed_mps", "expected"),
    [
        ((-3.0, 3.0), 20.0, ""),  # v_min start, symmetric box: the bound turns as tightly as the vehicle can
        ((-4.27, 2.16), 24.2, "lateral box"),  # v_min^2 / 2.16 = 271 m to the right, against r_min 161 m
        ((-3.0, 3.0), 40.0, "start speed"),  # 40^2 / 3 = 533 m until it has braked, against 500 m
        ((-4.27, 2.16), 40.0, "lateral box+start speed"),  # both: 271 m at v_min, 741 m at the start
    ],
)
def test_the_reason_a_bound_is_loose(ay_box: tuple[float, float], start_speed_mps: float, expected: str) -> None:
    from companion.dynamics import VehicleLimits
    from companion.planner._shooting import _why_not_tight

    r_min = 161.0 if ay_box[1] == 2.16 else 500.0
    v_min = 24.2 if ay_box[1] == 2.16 else 20.0
    lim = VehicleLimits(
        v_min_mps=v_min, v_max_mps=2 * v_min, accel_body_x_mps2=(-3.0, 3.0), accel_body_y_mps2=ay_box, r_min_m=r_min
    )
    sc = Scenario(
        start=StartState(north_m=0.0, east_m=0.0, v_north_mps=start_speed_mps, v_east_mps=0.0),
        circle=TargetCircle(north_m=3000.0, east_m=0.0, radius_m=600.0),
        limits=lim,
    )
    why = _why_not_tight(sc, lim.bound_turn_radius_m)
    if not expected:
        assert why == ""
    else:
        assert all(reason in why for reason in expected.split("+")) and "not tight here" in why
        assert ("lateral box" in why) == ("lateral box" in expected) and ("start speed" in why) == (
            "start speed" in expected
        )
