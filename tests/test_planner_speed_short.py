"""The speed cost on a short transfer from a fast start (found by the 1000-run tracking study, run 174 of seed 1).

At 30 m/s, 122 m from the circle, the vehicle cannot brake to v_min (20 m/s, 3 m/s^2: 3.3 s and 83 m) and still
arrive tangent, so no final time near the slowest profile's (about 5.3 s) is feasible; the distance and time plans
take 4.1 s. The speed search used to look only at and above the slow profile's duration and returned "no feasible
final time", and the switching method then flew on without a plan.
"""

from __future__ import annotations

import dataclasses
import math

from companion.dynamics import VehicleLimits
from companion.planner import Scenario, StartState, TargetCircle, plan_transfer
from companion.planner.check import check_samples

SHORT_FAST = Scenario(
    start=StartState(north_m=113.703, east_m=-236.214, v_north_mps=-16.564, v_east_mps=-24.800),
    circle=TargetCircle(north_m=-394.518, east_m=-100.0, radius_m=500.0, direction="either"),
    limits=VehicleLimits(
        v_min_mps=20.0, v_max_mps=30.0, accel_body_x_mps2=(-3.0, 3.0), accel_body_y_mps2=(-3.0, 3.0), r_min_m=500.0
    ),
    cost="speed",
)


def test_a_short_transfer_from_a_fast_start_has_a_speed_plan() -> None:
    plan = plan_transfer(SHORT_FAST)
    assert plan.status in ("optimal", "feasible"), plan.message
    assert plan.samples is not None and check_samples(plan.samples, SHORT_FAST) == []
    # by hand: braking at 3 m/s^2 from 30 m/s, the vehicle covers 122 m in at least 122 / 30 = 4.07 s and, as the
    # 30 m/s start cannot reach 20 m/s within 122 m (it needs 83 m to brake, then 39 m at 20 m/s: 5.3 s), the
    # plan ends between those
    assert plan.duration_s is not None and 4.0 < plan.duration_s < 5.4
    # the least integral of v^2: at most the distance plan's (which the speed search could have flown instead)
    distance = plan_transfer(dataclasses.replace(SHORT_FAST, cost="distance"))
    assert distance.samples is not None and plan.cost is not None
    # the integral of |v|^2 of a zero-order-hold step (v linear in t): h (|v0|^2 + v0.v1 + |v1|^2) / 3
    v, h = distance.samples.velocity_ne, distance.samples.t_s[1:] - distance.samples.t_s[:-1]
    v0, v1 = v[:-1], v[1:]
    distance_v2 = float((h * ((v0 * v0).sum(1) + (v0 * v1).sum(1) + (v1 * v1).sum(1)) / 3.0).sum())
    assert plan.cost <= distance_v2 * (1 + 1e-6)
    assert math.isfinite(plan.cost)
