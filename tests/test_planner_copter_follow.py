"""A copter following a slowly moving target (FOLLOW_TARGET): ``v_min_mps = 0`` and ``r_min_m = 0``, as a PX4 or
ArduCopter user configures it, a start a few metres outside the target's new circle, moving nearly along it.

The 30-minute soak found such starts infeasible ("no feasible transfer found within the solver's iteration or
time budget", docs/reliability.md): 36 of the 48 starts of ``tools/copter_follow_sweep.py`` failed, the others
crawled. Every such transfer is flyable (brake, turn, join), so every one must plan and pass the checker.

With that fixed, the soak flown with ``r_min_m = 0`` still failed 2 of 33 and 3 of 95 replans (5 and 15 min of
vehicle time): starts 0.06-0.41 m from the new circle at 5 m/s, 11-12 deg off its tangent. The shooting solve
diverges there even from a feasible start, so the planner joins the circle directly
(:mod:`companion.planner._hover_join`); :data:`SOAK_NEAR_STARTS` are those five replans at full precision.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from companion.dynamics import VehicleLimits
from companion.planner import Scenario, StartState, TargetCircle, plan_transfer, scenario_from_dict
from companion.planner._hover_join import _duration_s, join_samples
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


#: the long soak's failing replans with ``r_min_m = 0`` (start north, east, v_north, v_east; circle north, east;
#: radius 50 m, either direction), captured from the planner's input at full precision (rounded, some plan)
SOAK_NEAR_STARTS = [
    (
        -149.93008955747177,
        100.48402084307487,
        0.26107948548638504,
        4.993179097755073,
        -99.99829857992104,
        107.39844320923343,
    ),
    (
        -24.706264743209218,
        200.41505756687195,
        -4.958265331933579,
        -0.6446742573932909,
        -21.145385094940718,
        249.99771088620776,
    ),
    (
        -149.88514948921062,
        101.5179927366855,
        0.33618605495043946,
        4.988685090928958,
        -99.99829857992104,
        107.99647657977124,
    ),
    (
        -63.700670613390336,
        299.71114691720874,
        4.971343603100099,
        -0.5345491370451605,
        -58.999671710058905,
        249.99771088620776,
    ),
    (
        -9.440543758559258,
        299.59718989816764,
        -4.959947901195988,
        0.6315986205031788,
        -6.458188459594707,
        249.99771088620776,
    ),
]


def soak_scenario(row: tuple[float, ...]) -> Scenario:
    n, e, vn, ve, cn, ce = row
    return Scenario(
        start=StartState(north_m=n, east_m=e, v_north_mps=vn, v_east_mps=ve),
        circle=TargetCircle(north_m=cn, east_m=ce, radius_m=50.0, direction="either"),
        limits=VehicleLimits(
            v_min_mps=0.0, v_max_mps=8.0, accel_body_x_mps2=(-2.0, 2.0), accel_body_y_mps2=(-2.0, 2.0), r_min_m=0.0
        ),
    )


@pytest.mark.parametrize("row", SOAK_NEAR_STARTS, ids=[f"soak-{i}" for i in range(len(SOAK_NEAR_STARTS))])
def test_the_soaks_near_circle_replans_plan(row: tuple[float, ...]) -> None:
    sc = soak_scenario(row)
    d = math.hypot(sc.start.north_m - sc.circle.north_m, sc.start.east_m - sc.circle.east_m)
    assert abs(d - 50.0) < 0.5  # the shape that failed: within half a metre of the circle, at 5 m/s
    assert_follow_plan_sound(sc)
    plan = plan_transfer(sc)
    # it joins along the direction it already flies (the other way is a turn-round of about 50 m)
    r = np.array([sc.start.north_m - sc.circle.north_m, sc.start.east_m - sc.circle.east_m])
    along = "cw" if r[0] * sc.start.v_east_mps - r[1] * sc.start.v_north_mps > 0 else "ccw"
    assert plan.arrival_direction == along


def test_the_joins_duration_rule_by_hand() -> None:
    # no offset, no radial speed: the shortest join, 2 s
    assert _duration_s(0.0, 0.0, 0.0, 1.0) == 2.0
    # 2 m out at rest radially: the cubic's peak acceleration is 6 x0 / T^2 = 12 / T^2 <= 1 -> T >= 3.46 s;
    # the steps 2, 2.5, 3.125, 3.906 s give 3.906 s
    assert _duration_s(2.0, 0.0, 0.0, 1.0) == pytest.approx(3.90625)
    # the centripetal share is taken first: 0.5 of 1 m/s^2 leaves 0.5, so 12 / T^2 <= 0.5 -> T >= 4.90 s: 6.10 s
    assert _duration_s(2.0, 0.0, 0.5, 1.0) == pytest.approx(6.103515625)
    # more centripetal acceleration than the share: no join
    assert _duration_s(0.0, 0.0, 1.5, 1.0) is None


def test_the_join_is_only_for_a_copter_moving_along_the_circle() -> None:
    sc = soak_scenario(SOAK_NEAR_STARTS[0])  # moving ccw (east, south of the centre)
    assert join_samples(sc, "cw") is None  # a turn-round: the shooting solve's
    ccw = join_samples(sc, "ccw")
    assert ccw is not None and check_samples(ccw, sc) == []
    at_rest = Scenario(start=replace_start(sc.start), circle=sc.circle, limits=sc.limits)
    assert join_samples(at_rest, "ccw") is None  # from a hover: on_circle_samples or the shooting solve


def replace_start(s: StartState) -> StartState:
    return StartState(north_m=s.north_m, east_m=s.east_m, v_north_mps=0.0, v_east_mps=0.0)


@st.composite
def near_scenarios(draw: st.DrawFn) -> Scenario:
    return follow_scenario(
        outside_m=draw(st.floats(-2.0, 2.0)),
        speed_mps=draw(st.floats(3.0, 5.0)),
        sense=draw(st.sampled_from([1.0, -1.0])),
        offset_rad=math.radians(draw(st.floats(-20.0, 20.0))),
        bearing_rad=draw(st.floats(-math.pi, math.pi)),
        radius_m=50.0,
    )


@settings(max_examples=12, deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(near_scenarios())
def test_every_start_near_the_circle_moving_along_it_plans(sc: Scenario) -> None:
    assert_follow_plan_sound(sc)
