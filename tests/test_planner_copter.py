"""Copter-scale plans (issue 10 row 14): limits hold between samples, not only at them."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from companion.dynamics import VehicleLimits
from companion.planner import Scenario, StartState, TargetCircle, plan_transfer
from companion.planner.check import check_samples

COPTER = VehicleLimits(
    v_min_mps=5.0, v_max_mps=12.0, accel_body_x_mps2=(-3.0, 3.0), accel_body_y_mps2=(-3.0, 3.0), r_min_m=50.0
)


def dense_extremes(sc: Scenario, plan_samples: object, n: int = 400) -> tuple[float, float]:
    """(least turn radius m, least speed m/s) on the flown zero-order-hold path, from ``n`` points per step."""
    smp = plan_samples
    v = smp.velocity_ne[:-1]  # type: ignore[attr-defined]
    a = smp.accel_ne[:-1]  # type: ignore[attr-defined]
    h = np.diff(smp.t_s)  # type: ignore[attr-defined]
    frac = np.linspace(0.0, 1.0, n + 1)
    w = v[:, None, :] + (h[:, None] * frac[None, :])[:, :, None] * a[:, None, :]
    speed = np.hypot(w[..., 0], w[..., 1])
    cross = np.abs(v[:, 0] * a[:, 1] - v[:, 1] * a[:, 0])[:, None]
    with np.errstate(divide="ignore"):
        radius = speed**3 / cross
    return float(np.min(radius)), float(np.min(speed[:, 1:]))


@pytest.mark.parametrize("direction", ["cw", "ccw", "either"])
def test_the_refused_copter_plan_of_row_14_is_planned_and_holds_r_min_between_samples(direction: str) -> None:
    # issue 10 row 14: start 6 m/s north at the origin, circle (300 N, 150 E) radius 100, limits 5-12 m/s,
    # +-3 m/s^2, r_min 50. Today's planner held curvature at each step's start, middle and end only; braking
    # through the turn put the slowest (tightest) point at 3/4 of a step, 49.01 m, and the check refused it.
    sc = Scenario(
        start=StartState(north_m=0.0, east_m=0.0, v_north_mps=6.0, v_east_mps=0.0),
        circle=TargetCircle(north_m=300.0, east_m=150.0, radius_m=100.0, direction=direction),  # type: ignore[arg-type]
        limits=COPTER,
    )
    plan = plan_transfer(sc)
    assert plan.ok, plan.message
    assert plan.samples is not None
    assert check_samples(plan.samples, sc) == []
    radius_m, speed_mps = dense_extremes(sc, plan.samples)
    # the interface allows 2 % between samples; the planner holds them to 1 % at each step's slowest point
    assert radius_m >= 50.0 / 1.01 * (1 - 1e-6)
    assert speed_mps >= 5.0 * (1 - 0.01) * (1 - 1e-6)
    # the straight-line distance to the circle is a crude bound no path can beat
    assert plan.length_m is not None and plan.length_m >= math.hypot(300.0, 150.0) - 100.0


@st.composite
def copter_scenarios(draw: st.DrawFn) -> Scenario:
    v_min = draw(st.floats(3.0, 8.0))
    v_max = v_min + draw(st.floats(4.0, 10.0))
    ax = (-draw(st.floats(2.0, 4.0)), draw(st.floats(2.0, 4.0)))
    ay = (-draw(st.floats(2.0, 4.0)), draw(st.floats(2.0, 4.0)))
    limits = VehicleLimits(
        v_min_mps=v_min,
        v_max_mps=v_max,
        accel_body_x_mps2=ax,
        accel_body_y_mps2=ay,
        r_min_m=draw(st.floats(20.0, 80.0)),
    )
    radius = limits.turn_radius_m * draw(st.floats(1.2, 2.5))
    dist = draw(st.floats(0.5, 5.0)) * radius
    bearing = draw(st.floats(-math.pi, math.pi))
    speed = draw(st.floats(v_min, v_max))
    heading = draw(st.floats(-math.pi, math.pi))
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


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(copter_scenarios())
def test_copter_scale_plans_keep_speed_and_turn_radius_between_samples(sc: Scenario) -> None:
    plan = plan_transfer(sc)
    if not plan.ok:
        # a fast start close to the circle can fail to plan (a shooting-solver limitation, not this row's):
        # it must then say so and carry no samples
        assert plan.status == "infeasible" and plan.samples is None and plan.message
        return
    assert plan.samples is not None
    assert check_samples(plan.samples, sc) == []
    radius_m, speed_mps = dense_extremes(sc, plan.samples)
    assert radius_m >= sc.limits.r_min_m / 1.01 * (1 - 1e-6)
    assert speed_mps >= sc.limits.v_min_mps * 0.99 * (1 - 1e-6)
