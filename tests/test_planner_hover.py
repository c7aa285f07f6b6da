"""Planning from a hover (issue 10 row 2): ``v_min_mps = 0`` declares a vehicle that can hover."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from planner_helpers import scenario_dict

from companion.dynamics import VehicleLimits
from companion.errors import ScenarioError
from companion.planner import Plan, Scenario, StartState, TargetCircle, plan_transfer, scenario_from_dict
from companion.planner.check import arrival_errors, check_samples

HOVER_SPEED_MPS = 0.5  # PX4/ArduCopter hover: below it the interface gives the vehicle no heading (docs/planner.md)


def copter(r_min_m: float = 0.0) -> VehicleLimits:
    return VehicleLimits(
        v_min_mps=0.0, v_max_mps=12.0, accel_body_x_mps2=(-3.0, 3.0), accel_body_y_mps2=(-3.0, 3.0), r_min_m=r_min_m
    )


def copter_dict(**overrides: object) -> dict[str, object]:
    base = {
        "limits.v_min_mps": 0.0,
        "limits.v_max_mps": 12.0,
        "limits.r_min_m": 0.0,
        "start.north_m": 0.0,
        "start.east_m": 0.0,
        "start.v_north_mps": 0.0,
        "start.v_east_mps": 0.0,
        "circle.north_m": 300.0,
        "circle.east_m": 150.0,
        "circle.radius_m": 100.0,
    }
    return scenario_dict(**{**base, **overrides})


def test_a_hover_start_is_accepted_when_v_min_is_zero() -> None:
    sc = scenario_from_dict(copter_dict())
    assert sc.limits.v_min_mps == 0.0 and sc.start.speed_mps == 0.0


@pytest.mark.parametrize(
    ("overrides", "field", "words"),
    [
        ({"limits.v_min_mps": -1.0}, "limits.v_min_mps", ">= 0"),
        ({"limits.v_max_mps": 0.8}, "limits.v_max_mps", "hover"),
        # a plane (v_min > 0) cannot start from rest; the error says how a copter declares itself
        ({"limits.v_min_mps": 5.0}, "start", "v_min_mps = 0"),
    ],
)
def test_what_makes_no_sense_is_refused_naming_the_field(overrides: dict[str, object], field: str, words: str) -> None:
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(copter_dict(**overrides))
    assert info.value.field == field
    assert words in str(info.value)


def assert_hover_plan_sound(plan: Plan, sc: Scenario) -> None:
    """Every limit at and between the samples, by the rules of a vehicle that can hover, recomputed here."""
    assert plan.ok, plan.message
    smp = plan.samples
    assert smp is not None
    assert check_samples(smp, sc) == []
    lim = sc.limits
    radius_err, tangent_err, direction = arrival_errors(smp, sc)
    assert radius_err <= 0.5 and tangent_err <= 0.5
    if sc.circle.direction != "either":
        assert direction == sc.circle.direction
    v, a, h = smp.velocity_ne[:-1], smp.accel_ne[:-1], np.diff(smp.t_s)
    assert float(np.max(h)) <= 2.0 + 1e-9
    frac = np.linspace(0.0, 1.0, 201)
    w = v[:, None, :] + (h[:, None] * frac)[:, :, None] * a[:, None, :]
    speed = np.hypot(w[..., 0], w[..., 1])
    assert float(np.max(speed)) <= lim.v_max_mps * 1.02
    (ax_lo, ax_hi), (ay_lo, ay_hi) = lim.accel_body_x_mps2, lim.accel_body_y_mps2
    a_max = min(-ax_lo, ax_hi, -ay_lo, ay_hi)  # the smallest half-width: the limit in every direction while hovering
    start_speed = np.hypot(v[:, 0], v[:, 1])
    hovering = start_speed < HOVER_SPEED_MPS
    assert np.all(np.hypot(a[hovering, 0], a[hovering, 1]) <= a_max * (1 + 1e-6))
    moving = ~hovering
    along = np.einsum("ij,ij->i", v[moving], a[moving]) / start_speed[moving]
    right = (v[moving, 0] * a[moving, 1] - v[moving, 1] * a[moving, 0]) / start_speed[moving]
    assert np.all((ax_lo * (1 + 1e-6) <= along) & (along <= ax_hi * (1 + 1e-6)))
    assert np.all((ay_lo * (1 + 1e-6) <= right) & (right <= ay_hi * (1 + 1e-6)))
    if lim.r_min_m > 0:
        cross = np.abs(v[:, 0] * a[:, 1] - v[:, 1] * a[:, 0])[:, None] * np.ones_like(speed)
        fast = speed >= HOVER_SPEED_MPS * 0.98
        assert np.all(cross[fast] / speed[fast] ** 3 <= 1.02 / lim.r_min_m)
    # the bound of a vehicle that can stop and turn on the spot: the distance to the circle
    d = math.hypot(sc.start.north_m - sc.circle.north_m, sc.start.east_m - sc.circle.east_m)
    bound = abs(d - sc.circle.radius_m)
    assert plan.lower_bound_m == pytest.approx(bound, abs=1e-6)
    assert plan.length_m is not None and plan.length_m >= bound * (1 - 1e-3)  # 0.1 %: the length's quadrature
    assert "degenerates" in plan.message


@pytest.mark.parametrize("direction", ["cw", "ccw", "either"])
@pytest.mark.parametrize("r_min_m", [0.0, 30.0])
def test_a_copter_plans_from_rest_onto_the_circle(direction: str, r_min_m: float) -> None:
    sc = Scenario(
        start=StartState(north_m=0.0, east_m=0.0, v_north_mps=0.0, v_east_mps=0.0),
        circle=TargetCircle(north_m=300.0, east_m=150.0, radius_m=100.0, direction=direction),  # type: ignore[arg-type]
        limits=copter(r_min_m),
    )
    plan = plan_transfer(sc)
    assert_hover_plan_sound(plan, sc)
    # no path is shorter than the straight line to the circle, and flying straight at it and pivoting there
    # (r_min 0) is nearly what the plan does; with r_min 30 m it must turn onto the circle
    assert plan.length_m is not None
    assert plan.length_m <= (math.hypot(300.0, 150.0) - 100.0) * (1.01 if r_min_m == 0 else 1.2)


@st.composite
def hover_scenarios(draw: st.DrawFn) -> Scenario:
    r_min = draw(st.sampled_from([0.0, draw(st.floats(5.0, 50.0))]))
    v_max = draw(st.floats(5.0, 15.0))
    ax = (-draw(st.floats(2.0, 4.0)), draw(st.floats(2.0, 4.0)))
    ay = (-draw(st.floats(2.0, 4.0)), draw(st.floats(2.0, 4.0)))
    limits = VehicleLimits(v_min_mps=0.0, v_max_mps=v_max, accel_body_x_mps2=ax, accel_body_y_mps2=ay, r_min_m=r_min)
    radius = max(r_min, 20.0) * draw(st.floats(1.0, 4.0))
    dist = radius * draw(st.floats(0.0, 4.0))
    bearing = draw(st.floats(-math.pi, math.pi))
    speed = draw(st.sampled_from([0.0, draw(st.floats(0.0, 0.3)), draw(st.floats(0.0, v_max))]))
    heading = draw(st.floats(-math.pi, math.pi))
    if speed > 0.3 and r_min > 0.0:
        # known limitation: a copter with r_min that is already moving within a braking distance or so of the
        # circle is a transfer of a few metres, on which SLSQP diverges (the plan then fails and says so); keep
        # away from it. With r_min 0 the solve holds a radius of its own and plans these
        # (tests/test_planner_copter_follow.py)
        a_min = min(-ax[0], ax[1], -ay[0], ay[1])
        assume(abs(dist - radius) >= speed**2 / a_min + 20.0)
    return Scenario(
        start=StartState(
            north_m=0.0, east_m=0.0, v_north_mps=speed * math.cos(heading), v_east_mps=speed * math.sin(heading)
        ),
        circle=TargetCircle(
            north_m=dist * math.cos(bearing),
            east_m=dist * math.sin(bearing),
            radius_m=radius,
            direction=draw(st.sampled_from(["cw", "ccw", "either"])),
        ),
        limits=limits,
    )


# derandomized: the same 15 examples every run (see the known limitation in hover_scenarios)
@settings(max_examples=15, deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(hover_scenarios())
def test_hover_capable_plans_keep_every_limit_and_are_never_shorter_than_the_bound(sc: Scenario) -> None:
    plan = plan_transfer(sc)
    if not plan.ok:
        # known limitation (README): some hover transfers with r_min fail to plan; the failure must say so, with no
        # samples. With r_min 0 every one plans (the follow-target defect of the soak, tests/test_planner_copter_follow.py)
        assert sc.limits.r_min_m > 0.0, plan.message
        assert plan.status == "infeasible" and plan.samples is None and plan.message
        return
    assert_hover_plan_sound(plan, sc)
