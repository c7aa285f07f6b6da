"""A copter following a slowly moving target (FOLLOW_TARGET): ``v_min_mps = 0`` and ``r_min_m = 0``, as a PX4 or
ArduCopter user configures it, a start a few metres outside the target's new circle, moving nearly along it.

The 30-minute soak found such starts infeasible ("no feasible transfer found within the solver's iteration or
time budget", docs/reliability.md): 36 of the 48 starts of ``tools/copter_follow_sweep.py`` failed, the others
crawled. Every such transfer is flyable (brake, turn, join), so every one must plan and pass the checker.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from companion.dynamics import VehicleLimits
from companion.planner import Scenario, StartState, TargetCircle, plan_transfer, scenario_from_dict
from companion.planner.check import arrival_errors, check_samples

#: the reproducer of docs/reliability.md: 10 m outside a 50 m circle, 5 m/s along it, the soak's copter
REPRODUCER = {
    "start": {"north_m": 0.0, "east_m": -60.0, "v_north_mps": -5.0, "v_east_mps": 0.0},
    "circle": {"north_m": 0.0, "east_m": 0.0, "radius_m": 50.0, "direction": "either"},
    "limits": {
        "v_min_mps": 0.0,
        "v_max_mps": 8.0,
        "accel_body_x_mps2": [-2.0, 2.0],
        "accel_body_y_mps2": [-2.0, 2.0],
        "r_min_m": 0.0,
    },
}


def assert_follow_plan_sound(sc: Scenario) -> None:
    plan = plan_transfer(sc)
    assert plan.ok, plan.message
    assert plan.samples is not None
    assert check_samples(plan.samples, sc) == []
    radius_err, tangent_err, _ = arrival_errors(plan.samples, sc)
    assert radius_err <= 0.5 and tangent_err <= 0.5
    # no path onto the circle is shorter than the distance to it (the copter can stop and turn on the spot)
    d = math.hypot(sc.start.north_m - sc.circle.north_m, sc.start.east_m - sc.circle.east_m)
    assert plan.length_m is not None and plan.length_m >= abs(d - sc.circle.radius_m) * (1 - 1e-3)
    # it does not crawl: on average at least half its start speed (it need not slow down below that to turn
    # at the radius its lateral box allows at half the orbit speed; the soak's plans crawled at 0.5-1.5 m/s)
    assert plan.duration_s is not None
    assert plan.duration_s <= plan.length_m / (0.5 * sc.start.speed_mps)


def test_the_soaks_reproducer_plans_and_flies_at_speed() -> None:
    sc = scenario_from_dict(REPRODUCER)
    assert_follow_plan_sound(sc)
    plan = plan_transfer(sc)
    # 10 m to the circle: a turn-in that joins it within about a sixth of the circle, not a long way round
    assert plan.length_m is not None and plan.length_m <= 10.0 + 2.0 * math.pi * 50.0 / 6.0


@pytest.mark.parametrize("sense", [1.0, -1.0])
def test_a_start_just_outside_the_circle_moving_along_it_plans(sense: float) -> None:
    # 2 m outside, 5 m/s along the tangent: the hardest of the soak's starts (all 12 at 2 m failed or crawled)
    sc = follow_scenario(outside_m=2.0, speed_mps=5.0, sense=sense, offset_rad=0.0, bearing_rad=0.3, radius_m=50.0)
    assert_follow_plan_sound(sc)


def follow_scenario(
    *, outside_m: float, speed_mps: float, sense: float, offset_rad: float, bearing_rad: float, radius_m: float
) -> Scenario:
    """A start ``outside_m`` outside a circle at the origin, at ``bearing_rad`` from north (NED), moving at
    ``speed_mps`` along the tangent of sense ``sense`` (+1 cw seen from above) turned ``offset_rad`` outward."""
    d = radius_m + outside_m
    radial = np.array([math.cos(bearing_rad), math.sin(bearing_rad)])
    tangent = sense * np.array([-radial[1], radial[0]])
    v = speed_mps * (math.cos(offset_rad) * tangent + math.sin(offset_rad) * radial)
    limits = VehicleLimits(
        v_min_mps=0.0, v_max_mps=8.0, accel_body_x_mps2=(-2.0, 2.0), accel_body_y_mps2=(-2.0, 2.0), r_min_m=0.0
    )
    return Scenario(
        start=StartState(north_m=d * radial[0], east_m=d * radial[1], v_north_mps=float(v[0]), v_east_mps=float(v[1])),
        circle=TargetCircle(north_m=0.0, east_m=0.0, radius_m=radius_m, direction="either"),
        limits=limits,
    )


@st.composite
def follow_scenarios(draw: st.DrawFn) -> Scenario:
    return follow_scenario(
        outside_m=draw(st.floats(2.0, 15.0)),
        speed_mps=draw(st.floats(1.0, 5.0)),
        sense=draw(st.sampled_from([1.0, -1.0])),
        offset_rad=math.radians(draw(st.floats(-20.0, 20.0))),
        bearing_rad=draw(st.floats(-math.pi, math.pi)),
        radius_m=draw(st.floats(30.0, 80.0)),
    )


# derandomized: the same examples every run
@settings(max_examples=20, deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(follow_scenarios())
def test_every_follow_target_start_plans_feasible_and_at_speed(sc: Scenario) -> None:
    assert_follow_plan_sound(sc)
