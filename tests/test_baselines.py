"""The Chapter 4 baselines: Table 4.1 reproduced, the true Dubins bound, receding horizon, and their limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from companion.baselines import (
    initial_circle_of,
    plan_dubins,
    plan_dubins_thesis,
    plan_receding_horizon,
    sweep_receding_horizon,
)
from companion.baselines._cost_to_go import completion_cost_to_go, dubins_table
from companion.baselines._dubins_thesis import tangent_departure
from companion.baselines._receding_horizon import _build_tree, run_receding_horizon
from companion.baselines.thesis import (
    EXIT_ANGLES_DEG,
    INITIAL_CIRCLE,
    LOWER_BOUND_M,
    TABLE_4_1_DUBINS_M,
    TARGET_CIRCLE,
    thesis_scenario,
)
from companion.dynamics import DEFAULT_THESIS_LIMITS, body_from_ned, cross2, curvature_per_m
from companion.errors import ScenarioError
from companion.planner import Plan, Scenario, StartState, TargetCircle
from companion.planner.dubins import shortest_path_to_circle


def assert_flies_its_primitives(plan: Plan, scenario: Scenario, *, reversed_start: bool = False) -> None:
    """Constant v_min, curvature and body accelerations within the limits, continuous, ends tangent on the circle.

    ``reversed_start``: the thesis' own accounting (arc flown backwards, a cusp): only the geometry is checked.
    """
    assert plan.ok != reversed_start, plan.message
    s = plan.samples
    assert s is not None
    lim = scenario.limits
    v = np.hypot(s.v_north_mps, s.v_east_mps)
    np.testing.assert_allclose(v, lim.v_min_mps, rtol=1e-9)
    # starts where the vehicle is, with its velocity (or exactly reversed, for the thesis' own accounting)
    np.testing.assert_allclose(s.position_ne[0], scenario.start.position_ne, atol=1e-6)
    sign = -1.0 if reversed_start else 1.0
    np.testing.assert_allclose(
        s.velocity_ne[0], sign * scenario.start.velocity_ne * lim.v_min_mps / scenario.start.speed_mps, atol=1e-9
    )
    # continuous: consecutive samples no further apart than the speed allows, and the length adds up
    dt = np.diff(s.t_s)
    assert np.all(dt > 0.0)
    step = np.hypot(np.diff(s.north_m), np.diff(s.east_m))
    assert np.all(step <= lim.v_min_mps * dt * (1.0 + 1e-9))
    assert plan.length_m == pytest.approx(lim.v_min_mps * s.t_s[-1], rel=1e-12)
    # (across the thesis' cusp one chord cuts the corner, by up to two sample steps)
    assert float(step.sum()) == pytest.approx(
        plan.length_m, rel=2e-3, abs=2.0 * lim.v_min_mps * float(dt.max()) if reversed_start else 0.0
    )
    if not reversed_start:
        assert_controls_within_limits(plan, scenario)
    assert_ends_on_the_circle(plan, scenario)


def assert_controls_within_limits(plan: Plan, scenario: Scenario) -> None:
    s = plan.samples
    assert s is not None
    lim = scenario.limits
    # controls within the box and the turn radius (mean acceleration over each step)
    along, right = body_from_ned(s.velocity_ne[:-1], s.accel_ne[:-1])
    assert np.all(along >= lim.accel_body_x_mps2[0] - 1e-9) and np.all(along <= lim.accel_body_x_mps2[1] + 1e-9)
    assert np.all(right >= lim.accel_body_y_mps2[0] - 1e-9) and np.all(right <= lim.accel_body_y_mps2[1] + 1e-9)
    kappa = curvature_per_m(s.velocity_ne[:-1], s.accel_ne[:-1])
    assert np.all(np.abs(kappa) <= 1.0 / lim.turn_radius_m * (1.0 + 1e-9))


def assert_ends_on_the_circle(plan: Plan, scenario: Scenario) -> None:
    s = plan.samples
    assert s is not None
    lim = scenario.limits
    # ends on the circle, tangent to it, in the reported direction
    radial = s.position_ne[-1] - scenario.circle.centre_ne
    assert float(np.hypot(*radial)) == pytest.approx(scenario.circle.radius_m, abs=1e-6)
    v_end = s.velocity_ne[-1]
    assert abs(float(np.dot(radial, v_end))) / (scenario.circle.radius_m * lim.v_min_mps) < 1e-6
    assert plan.arrival_direction == ("cw" if float(cross2(radial, v_end)) > 0 else "ccw")
    if scenario.circle.direction != "either":
        assert plan.arrival_direction == scenario.circle.direction
    # the last acceleration keeps it on the circle
    a_end = s.accel_ne[-1]
    assert float(np.hypot(*a_end)) == pytest.approx(lim.v_min_mps**2 / scenario.circle.radius_m, rel=1e-9)
    assert float(np.dot(a_end, radial)) < 0.0


# ---------------------------------------------------------------- thesis' Dubins (Section 4.3, Table 4.1)


def test_thesis_tangent_lines_are_the_published_ones():
    c0, c1 = INITIAL_CIRCLE.centre_ne, TARGET_CIRCLE.centre_ne
    outer = tangent_departure(c0, 500.0, -1, c1, 500.0, -1)
    inner = tangent_departure(c0, 500.0, -1, c1, 500.0, 1)
    assert outer is not None and inner is not None
    # thesis angle = atan2(north, east) of the departure radial
    assert math.degrees(math.atan2(outer[0][0], outer[0][1])) == pytest.approx(-90.0, abs=1e-9)
    assert outer[1] == pytest.approx(1500.0, abs=1e-9)
    assert math.degrees(math.atan2(inner[0][0], inner[0][1])) == pytest.approx(-48.19, abs=0.005)
    assert inner[1] == pytest.approx(1118.04, abs=0.01)  # 500 sqrt(5) = 1118.034; the thesis prints 1118.04


@pytest.mark.parametrize("angle", EXIT_ANGLES_DEG)
def test_table_4_1_dubins_column_reproduced_to_a_tenth_of_a_metre(angle):
    scenario = thesis_scenario(angle)
    plan = plan_dubins_thesis(scenario, initial_circle=INITIAL_CIRCLE)
    assert plan.planner == "dubins-thesis"
    assert plan.length_m == pytest.approx(TABLE_4_1_DUBINS_M[angle], abs=0.1)
    # the default initial circle (min-radius ccw circle through the start) is the thesis' one
    assert plan_dubins_thesis(scenario).length_m == pytest.approx(plan.length_m, abs=1e-6)
    reversed_start = "against its direction" in plan.message
    assert reversed_start == (angle > -48.19)  # the thesis flies the arc back to -90 deg for these
    assert plan.status == ("infeasible" if reversed_start else "feasible")
    assert_flies_its_primitives(plan, scenario, reversed_start=reversed_start)
    # the first branch arrives in the opposite sense (inner tangent), the second in the same (outer)
    assert plan.arrival_direction == ("cw" if -90 < angle <= -48.19 else "ccw")


@pytest.mark.parametrize("angle", [-90, -60, -45, 30, 60])
def test_forward_accounting_is_flyable_and_never_shorter_where_the_thesis_flies_forward(angle):
    scenario = thesis_scenario(angle)
    plan = plan_dubins_thesis(scenario, initial_circle=INITIAL_CIRCLE, accounting="forward")
    assert_flies_its_primitives(plan, scenario)
    assert plan.length_m >= LOWER_BOUND_M[angle] - 0.1
    if -90 < angle <= -48.19:
        assert plan.length_m == pytest.approx(TABLE_4_1_DUBINS_M[angle], abs=0.1)
    if angle == -90:  # going on round to the inner tangent (1482.9 m) beats the thesis' 1500 m
        assert plan.length_m == pytest.approx(500.0 * math.radians(90 - 48.1897) + 1118.034, abs=0.1)


def test_thesis_dubins_rejects_a_start_off_the_initial_circle():
    scenario = thesis_scenario(0)
    off = TargetCircle(north_m=0.0, east_m=-100.0, radius_m=500.0, direction="ccw")
    with pytest.raises(ScenarioError, match="start"):
        plan_dubins_thesis(scenario, initial_circle=off)
    with pytest.raises(ScenarioError, match="accounting"):
        plan_dubins_thesis(scenario, accounting="backwards")  # type: ignore[arg-type]


def test_initial_circle_inferred_from_the_start():
    c = initial_circle_of(thesis_scenario(30), "ccw")
    assert (c.north_m, c.east_m, c.radius_m) == pytest.approx((0.0, 0.0, 500.0), abs=1e-9)


def test_no_tangent_line_is_infeasible_not_an_error():
    # a target circle inside the initial one: no common tangent
    scenario = Scenario(
        start=thesis_scenario(0).start,
        circle=TargetCircle(north_m=0.0, east_m=0.0, radius_m=500.0, direction="cw"),
        limits=DEFAULT_THESIS_LIMITS,
    )
    plan = plan_dubins_thesis(scenario, initial_circle=INITIAL_CIRCLE)
    assert plan.status == "infeasible" and plan.samples is None and "tangent" in plan.message


# ---------------------------------------------------------------- the true Dubins bound


@pytest.mark.parametrize("angle", EXIT_ANGLES_DEG)
def test_true_dubins_equals_the_project_reference_lower_bound(angle):
    # LOWER_BOUND_M is the project's reference computation (companion/data/thesis_scenario.json), not a number
    # the thesis published: the thesis gives no lower bound.
    scenario = thesis_scenario(angle)
    plan = plan_dubins(scenario)
    assert plan.planner == "dubins" and plan.status == "optimal"
    assert plan.length_m == pytest.approx(LOWER_BOUND_M[angle], abs=0.1)
    assert plan.lower_bound_m == plan.length_m and plan.gap == 0.0
    assert_flies_its_primitives(plan, scenario)


# ---------------------------------------------------------------- receding horizon


def test_horizon_node_count_is_the_thesis_equation_2_67():
    # T = 10, dt = 2: N = 5, 3 + 9 + 27 + 81 + 243 = 363 nodes
    tree = _build_tree(5, 40.0, 500.0)
    assert len(tree.depth) == 363
    assert np.bincount(tree.depth).tolist() == [0, 3, 9, 27, 81, 243]
    run = run_receding_horizon(thesis_scenario(-45), horizon_s=10.0, step_s=2.0)
    assert run.n_steps == 5 and run.n_nodes_costed == 363 * run.n_horizons


@pytest.mark.parametrize(("circle_radius_m", "direction"), [(500.0, "either"), (700.0, "cw"), (700.0, "ccw")])
def test_dubins_cost_to_go_table_matches_the_exact_length(circle_radius_m, direction):
    directions = ("ccw", "cw") if direction == "either" else (direction,)
    table = dubins_table(500.0, circle_radius_m, directions, 5000.0)
    rng = np.random.default_rng(7)
    centre = TARGET_CIRCLE.centre_ne
    errors = []
    for _ in range(60):
        p = centre + rng.uniform(-3000.0, 3000.0, 2)
        psi = float(rng.uniform(0.0, 2 * math.pi))
        h = float(table.lookup(p[None], np.array([psi]), centre)[0])
        errors.append(h - shortest_path_to_circle(p, psi, centre, circle_radius_m, direction, 500.0).length_m)
    err = np.abs(np.array(errors))
    assert np.median(err) < 0.5
    assert np.percentile(err, 90) < 3.0
    # far beyond the table: extended by the radial distance, still close to exact for a pose heading straight in
    far = centre + np.array([-9000.0, 0.0])
    exact = shortest_path_to_circle(far, 0.0, centre, circle_radius_m, direction, 500.0).length_m
    assert float(table.lookup(far[None], np.array([0.0]), centre)[0]) == pytest.approx(exact, rel=0.01)


def test_completion_cost_to_go_is_a_flyable_completion_never_shorter_than_exact():
    rng = np.random.default_rng(11)
    centre = TARGET_CIRCLE.centre_ne
    for _ in range(60):
        p = centre + rng.uniform(-3000.0, 3000.0, 2)
        psi = float(rng.uniform(0.0, 2 * math.pi))
        h = float(completion_cost_to_go(p[None], np.array([psi]), centre, 500.0, ("cw", "ccw"), 500.0)[0])
        exact = shortest_path_to_circle(p, psi, centre, 500.0, "either", 500.0).length_m
        assert h >= exact - 1e-6
    # the thesis' own -90 deg start: the outer tangent line is straight ahead, 1500 m
    sc = thesis_scenario(-90)
    h = completion_cost_to_go(sc.start.position_ne[None], np.array([math.pi / 2]), centre, 500.0, ("ccw",), 500.0)[0]
    assert h == pytest.approx(1500.0, abs=1e-6)


@pytest.mark.parametrize(
    ("cost_to_go", "select", "fly"), [("dubins", "any", "branch"), ("completion", "leaves", "first")]
)
def test_receding_horizon_variants_obey_their_primitives(cost_to_go, select, fly):
    scenario = thesis_scenario(-30)
    plan = plan_receding_horizon(scenario, horizon_s=8.0, step_s=2.0, cost_to_go=cost_to_go, select=select, fly=fly)
    assert_flies_its_primitives(plan, scenario)
    assert plan.length_m >= LOWER_BOUND_M[-30] - 0.05
    assert f"cost-to-go {cost_to_go}, select {select}, fly {fly}" in plan.message


@pytest.mark.parametrize("angle", [-90, -45, 15, 60])
def test_receding_horizon_obeys_its_primitives_and_ends_on_the_circle(angle):
    scenario = thesis_scenario(angle)
    plan = plan_receding_horizon(scenario, horizon_s=14.0, step_s=2.0)
    assert plan.planner == "receding-horizon"
    assert_flies_its_primitives(plan, scenario)
    # a continuous curvature-bounded path: never below the continuous bound
    assert plan.length_m >= LOWER_BOUND_M[angle] - 0.05
    assert plan.gap is not None and plan.gap >= -1e-4


def test_receding_horizon_flies_only_straight_and_full_turns():
    scenario = thesis_scenario(0)
    run = run_receding_horizon(scenario, horizon_s=6.0, step_s=2.0, fly="first")
    assert run.plan.ok
    assert run.n_horizons == run.n_steps_flown > 10  # one step per horizon
    plan = plan_receding_horizon(scenario, horizon_s=6.0, step_s=2.0, sample_dt_s=0.25)
    s = plan.samples
    assert s is not None
    heading = np.unwrap(np.arctan2(s.v_east_mps, s.v_north_mps))
    rate = np.diff(heading) / np.diff(s.t_s)
    full = DEFAULT_THESIS_LIMITS.v_min_mps / DEFAULT_THESIS_LIMITS.turn_radius_m
    # away from joints the turn rate is exactly 0 or +-v/R
    near = np.isclose(np.abs(rate), 0.0, atol=1e-9) | np.isclose(np.abs(rate), full, rtol=1e-9)
    assert near.mean() > 0.8
    assert np.all(np.abs(rate) <= full * (1 + 1e-9))


def test_receding_horizon_sweep_picks_the_shortest_arrival():
    scenario = thesis_scenario(-30)
    sweep = sweep_receding_horizon(scenario, [(4.0, 2.0), (10.0, 2.5), (14.0, 3.5)])
    lengths = sweep.lengths_m()
    assert sweep.best is not None
    assert sweep.best.length_m == pytest.approx(float(np.min(lengths)))
    assert all(r.length_m >= LOWER_BOUND_M[-30] - 0.05 for r in sweep.runs)


def test_receding_horizon_gives_up_as_infeasible_when_out_of_time():
    plan = plan_receding_horizon(thesis_scenario(60), horizon_s=4.0, step_s=2.0, max_flight_s=20.0)
    assert plan.status == "infeasible" and plan.samples is None and "did not arrive" in plan.message


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"horizon_s": 10.0, "step_s": 0.0}, "step_s"),
        ({"horizon_s": 1.0, "step_s": 2.0}, "horizon_s"),
        ({"horizon_s": 30.0, "step_s": 1.0}, "horizon_s"),  # 3^30 nodes
        ({"cost_to_go": "magic"}, "cost_to_go"),
        ({"fly": "all"}, "fly"),
        ({"select": "best"}, "select"),
    ],
)
def test_receding_horizon_bad_settings_name_the_field(kwargs, field):
    with pytest.raises(ScenarioError) as info:
        plan_receding_horizon(thesis_scenario(0), **kwargs)
    assert info.value.field == field


def test_baselines_need_a_vehicle_that_cannot_hover():
    lim = DEFAULT_THESIS_LIMITS
    hover = type(lim)(v_min_mps=0.0, v_max_mps=10.0, accel_body_x_mps2=(-3, 3), accel_body_y_mps2=(-3, 3), r_min_m=0.0)
    scenario = Scenario(start=thesis_scenario(0).start, circle=TARGET_CIRCLE, limits=hover)
    for planner in (plan_dubins, plan_dubins_thesis, plan_receding_horizon):
        with pytest.raises(ScenarioError, match="v_min"):
            planner(scenario)


@st.composite
def scenarios(draw):
    bearing = draw(st.floats(0.0, 2 * math.pi))
    dist = draw(st.floats(900.0, 3000.0))
    radius = draw(st.sampled_from([500.0, 800.0]))  # few geometries, so the cost-to-go tables are reused
    heading = draw(st.floats(0.0, 2 * math.pi))
    direction = draw(st.sampled_from(["cw", "ccw", "either"]))
    v = DEFAULT_THESIS_LIMITS.v_min_mps
    return Scenario(
        start=StartState(north_m=0.0, east_m=0.0, v_north_mps=v * math.cos(heading), v_east_mps=v * math.sin(heading)),
        circle=TargetCircle(
            north_m=dist * math.cos(bearing), east_m=dist * math.sin(bearing), radius_m=radius, direction=direction
        ),
        limits=DEFAULT_THESIS_LIMITS,
    )


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios(), st.sampled_from([(6.0, 2.0), (12.0, 3.0), (10.0, 2.5)]))
def test_every_baseline_obeys_its_primitives_on_random_scenarios(scenario, t_dt):
    dubins = plan_dubins(scenario)
    assert_flies_its_primitives(dubins, scenario)
    rh = plan_receding_horizon(scenario, horizon_s=t_dt[0], step_s=t_dt[1])
    if rh.ok:
        assert_flies_its_primitives(rh, scenario)
        assert rh.length_m >= dubins.length_m - 0.05
    forward = plan_dubins_thesis(scenario, accounting="forward")
    if forward.ok:
        assert_flies_its_primitives(forward, scenario)
        assert forward.length_m >= dubins.length_m - 0.05
    thesis = plan_dubins_thesis(scenario)
    if thesis.samples is not None:
        assert_flies_its_primitives(thesis, scenario, reversed_start=not thesis.ok)
        arc_deg = float(thesis.message.split(" deg")[0].rsplit(" ", 1)[-1])
        assert 0.0 <= arc_deg <= 180.0 + 1e-9  # the shorter way round to the chosen departure point


def test_public_names_are_pinned():
    import companion.baselines as baselines

    assert sorted(baselines.__all__) == [
        "RecedingHorizonRun",
        "RecedingHorizonSweep",
        "initial_circle_of",
        "plan_dubins",
        "plan_dubins_thesis",
        "plan_receding_horizon",
        "sweep_receding_horizon",
    ]
    for name in baselines.__all__:
        assert getattr(baselines, name) is not None
