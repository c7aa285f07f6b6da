"""The lower bound never exceeds the length of a feasible path: against random feasible controls and plans."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from planner_helpers import scenarios

from companion.dynamics import VehicleLimits, saturate_accel, zoh_step
from companion.planner import Scenario, StartState, TargetCircle, path_length_m, plan_transfer
from companion.planner._bound import lower_bound_m


@st.composite
def flown_transfers(draw: st.DrawFn) -> tuple[Scenario, float]:
    """A random vehicle flies random controls (saturated to its limits); the circle is then put where it ends,
    tangent to its velocity, so the flown path is a feasible transfer. Returns (scenario, flown length m)."""
    hover = draw(st.booleans())
    v_min = 0.0 if hover else draw(st.floats(8.0, 25.0))
    v_max = (v_min if not hover else 4.0) * draw(st.floats(1.2, 2.0)) + (0.0 if not hover else 4.0)
    limits = VehicleLimits(
        v_min_mps=v_min,
        v_max_mps=v_max,
        accel_body_x_mps2=(-draw(st.floats(1.5, 5.0)), draw(st.floats(1.5, 5.0))),
        accel_body_y_mps2=(-draw(st.floats(1.5, 5.0)), draw(st.floats(1.5, 5.0))),
        r_min_m=draw(st.floats(0.0, 300.0)) if not hover else draw(st.sampled_from([0.0, 20.0])),
    )
    speed = draw(st.sampled_from([max(v_min, 1.0), draw(st.floats(max(v_min, 1.0), v_max))]))
    heading = draw(st.floats(-math.pi, math.pi))
    p = np.zeros(2)
    v = speed * np.array([math.cos(heading), math.sin(heading)])
    start = StartState(north_m=0.0, east_m=0.0, v_north_mps=float(v[0]), v_east_mps=float(v[1]))
    dt = draw(st.floats(0.05, 0.3))
    # controls: up to four segments of hard turns and straights, as the shortest paths are made of (so that the
    # flown length comes close to the bound), commanded far beyond the box and saturated by the shared dynamics;
    # no along-track command, so the speed never dips inside a step and the limits hold between samples too
    segments = draw(st.lists(st.tuples(st.sampled_from([-1.0, 0.0, 1.0]), st.integers(1, 150)), min_size=1, max_size=4))
    length = 0.0
    speeds = [speed]
    cross_over_speed3 = []
    for turn, steps in segments:
        for _ in range(steps):
            s = float(np.hypot(*v))
            t = v / s if s > 1e-6 else np.array([1.0, 0.0])
            a = saturate_accel(v, 100.0 * turn * np.array([-t[1], t[0]]), limits, dt)
            frac = np.linspace(0.0, 1.0, 21)
            w = v[None, :] + (dt * frac)[:, None] * a[None, :]
            sw = np.hypot(w[:, 0], w[:, 1])
            length += float(np.sum(0.5 * (sw[1:] + sw[:-1]) * np.diff(dt * frac)))
            speeds += list(sw)
            if not hover:
                cross_over_speed3 += list(abs(float(v[0] * a[1] - v[1] * a[0])) / sw**3)
            p, v = zoh_step(p, v, a, dt)
    # the bound holds for paths that keep the limits everywhere; saturation holds them at the samples, so keep
    # the examples whose flown path keeps them between samples too (computed here, not by the planner)
    a_side = max(-limits.accel_body_y_mps2[0], limits.accel_body_y_mps2[1])
    if not hover:
        tightest_m = max(limits.r_min_m, v_min**2 / a_side)
        assume(min(speeds) >= v_min * (1 - 1e-9))
        assume(max(speeds) <= v_max * (1 + 1e-9))
        assume(max(cross_over_speed3) <= 1.0 / tightest_m * (1 + 1e-9))
    s = float(np.hypot(*v))
    assume(s > 0.5)
    t = v / s
    direction = draw(st.sampled_from(["cw", "ccw"]))
    side = np.array([-t[1], t[0]]) if direction == "cw" else np.array([t[1], -t[0]])  # the centre's side
    turn = max(limits.r_min_m, v_min**2 / min(-limits.accel_body_y_mps2[0], limits.accel_body_y_mps2[1]), 1.0)
    radius = turn * draw(st.floats(1.0, 3.0))
    centre = p + radius * side
    circle = TargetCircle(north_m=float(centre[0]), east_m=float(centre[1]), radius_m=radius, direction=direction)  # type: ignore[arg-type]
    return Scenario(start=start, circle=circle, limits=limits), length


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(flown_transfers())
def test_the_bound_never_exceeds_the_length_of_a_path_flown_with_feasible_controls(
    case: tuple[Scenario, float],
) -> None:
    sc, flown_m = case
    bound = lower_bound_m(sc, [sc.circle.direction])  # type: ignore[list-item]
    assert bound <= flown_m * (1 + 1e-6) + 1e-6, (bound, flown_m)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios())
def test_plans_are_never_shorter_than_the_bound_beyond_the_between_sample_allowance(sc: Scenario) -> None:
    plan = plan_transfer(sc)
    if not plan.ok:
        return
    assert plan.samples is not None and plan.lower_bound_m is not None
    # a plan may turn up to 1 % tighter between samples than at them (the interface allows 2 %), which can make
    # it a little shorter than the bound of a path that never does; far less than that in practice
    assert path_length_m(plan.samples) >= plan.lower_bound_m * (1 - 0.005)


def test_a_start_on_the_circle_along_it_has_a_zero_bound() -> None:
    # hand computation: at the circle's west point flying north is cw (seen from above): already arrived
    lim = VehicleLimits(
        v_min_mps=20.0, v_max_mps=30.0, accel_body_x_mps2=(-3.0, 3.0), accel_body_y_mps2=(-3.0, 3.0), r_min_m=500.0
    )
    sc = Scenario(
        start=StartState(north_m=0.0, east_m=0.0, v_north_mps=20.0, v_east_mps=0.0),
        circle=TargetCircle(north_m=0.0, east_m=600.0, radius_m=600.0, direction="cw"),
        limits=lim,
    )
    assert lower_bound_m(sc, ["cw"]) < 1e-3


def test_the_least_flight_time_by_hand() -> None:
    from companion.planner._bound import min_time_s

    # from rest at 2 m/s^2 to 10 m/s: 5 s and 25 m; 100 m then take 5 s + 75 m / 10 m/s = 12.5 s
    assert abs(min_time_s(100.0, 0.0, 10.0, 2.0) - 12.5) < 1e-12
    # 16 m are flown before v_max: 16 = t^2 (a/2 = 1 m/s^2), t = 4 s
    assert abs(min_time_s(16.0, 0.0, 10.0, 2.0) - 4.0) < 1e-12
    # already at v_max
    assert abs(min_time_s(300.0, 30.0, 30.0, 3.0) - 10.0) < 1e-12


def test_a_time_plan_is_never_quicker_than_its_time_bound_and_reports_the_gap_in_time() -> None:
    from companion.planner.scenarios import random_scenarios, thesis_scenario

    for sc in [thesis_scenario(-60, "time"), *random_scenarios(3, seed=5, cost="time")]:
        plan = plan_transfer(sc)
        assert plan.ok, plan.message
        assert plan.lower_bound_s is not None and plan.duration_s is not None and plan.gap is not None
        # the length bound over v_max is a cruder bound, which lower_bound_s may never be below
        assert plan.lower_bound_s >= plan.lower_bound_m / sc.limits.v_max_mps - 1e-9  # type: ignore[operator]
        assert plan.duration_s >= plan.lower_bound_s
        assert abs(plan.gap - (plan.duration_s / plan.lower_bound_s - 1.0)) < 1e-12
