"""A hovering copter can be taken (issue 10 row 2): the configuration check, the request check and the
planner agree, and a request is never ACCEPTED and then refused by the planner for its input.

On real PX4 and ArduCopter `companion orbit` printed ACCEPTED, then the planner refused "start: speed 0 m/s
is outside the limits"; with `v_min_mps = 0` the configuration passed and every request then failed
"limits.v_min_mps: must be > 0".
"""

from __future__ import annotations

import math

import pytest
from test_service_core import Rig, acks

from companion.dynamics import VehicleLimits
from companion.errors import ConfigError
from companion.planner import plan_transfer
from companion.service._config import config_from_dict
from companion.service._core import StartPlanning

#: ArduCopter's defaults (WPNAV_SPEED 10 m/s, WPNAV_ACCEL 2.5 m/s^2), no minimum speed, no minimum turn radius
COPTER = {
    "v_min_mps": 0.0,
    "v_max_mps": 10.0,
    "accel_body_x_mps2": [-2.5, 2.5],
    "accel_body_y_mps2": [-2.5, 2.5],
    "r_min_m": 0.0,
}


class HoverRig(Rig):
    """A copter hovering 100 m above (20, -10) (PX4 SIH-like: a few cm/s of drift)."""

    def truth(self, t: float) -> tuple[tuple[float, float], tuple[float, float]]:
        return (20.0 + 0.01 * math.sin(t), -10.0), (0.01 * math.cos(t), 0.0)


def _rig(limits: dict[str, object]) -> HoverRig:
    lim = VehicleLimits(**{k: tuple(v) if isinstance(v, list) else v for k, v in limits.items()})  # type: ignore[arg-type]
    return HoverRig(kind="copter", limits=lim, default_speed_mps=5.0)


def _config_accepts(limits: dict[str, object]) -> bool:
    try:
        config_from_dict({"limits": limits})
    except ConfigError:
        return False
    return True


def test_config_check_and_request_check_agree_on_a_hover() -> None:
    rig = _rig(COPTER)
    (ack,) = acks(rig.orbit(radius=50.0, speed=5.0, x=0, y=150 * 10_000))
    assert (ack.result == 0) is _config_accepts(COPTER), rig.core.last_refusal
    if ack.result != 0:
        return  # refused up front, with the planner's reason, as the configuration check does
    job = next(o for o in rig.out if isinstance(o, StartPlanning))
    assert math.hypot(job.scenario.start.v_north_mps, job.scenario.start.v_east_mps) < 0.05  # from the hover
    assert (job.scenario.start.north_m, job.scenario.start.east_m) == pytest.approx((20.0, -10.0), abs=0.05)
    plan = plan_transfer(job.scenario)  # what the worker will do: accepted means plannable
    assert plan.ok, plan.message


def test_a_start_the_planner_refuses_is_denied_before_accepted() -> None:
    # a copter flying 20 m/s with limits of 5..12 m/s: the planner would refuse the start, so the request is
    # DENIED with its reason instead of ACCEPTED and then a planner refusal (a plane is planned at its cruise
    # speed by the fixed-wing executors, so its start speed is never the problem)
    lim = VehicleLimits(
        v_min_mps=5.0, v_max_mps=12.0, accel_body_x_mps2=(-3.0, 3.0), accel_body_y_mps2=(-3.0, 3.0), r_min_m=50.0
    )
    rig = Rig(kind="copter", limits=lim, default_speed_mps=8.0)
    (ack,) = acks(rig.orbit(radius=100.0, speed=8.0))
    assert ack.result == 2
    assert "start" in rig.core.last_refusal and "speed" in rig.core.last_refusal
    assert not any(isinstance(o, StartPlanning) for o in rig.out)


def test_a_plan_from_a_hover_that_took_effect_before_the_mode_request_starts_at_it() -> None:
    """Issue 10 row 5: a copter that enters OFFBOARD after its plan took effect starts behind by the
    difference (1.3 s in the simulator, from a hover). Hovering, it is still at the plan's start: the plan is
    moved to the mode request, so the first setpoint in control is the plan's start, not 1.5 s into it."""
    from companion.service import ControlState
    from companion.service._events import SendSetpoint

    lim = VehicleLimits(**{k: tuple(v) if isinstance(v, list) else v for k, v in COPTER.items()})  # type: ignore[arg-type]
    rig = HoverRig(kind="copter", limits=lim, default_speed_mps=5.0, latency_min_s=2.0, stream_warmup_s=3.0)
    rig.orbit(radius=50.0, speed=5.0, x=0, y=150 * 10_000)
    rig.run(0.3)
    job = next(o for o in rig.out if isinstance(o, StartPlanning))
    got = rig.core.plan_done(job.plan_id, plan_transfer(job.scenario), rig.t, solve_wall_s=0.01)
    rig.out += got
    t_eff = rig.core.active_plan_start_s
    assert rig.core.state is ControlState.STARTING and t_eff == pytest.approx(2.0, abs=0.06)
    rig.run(3.3)  # the mode is asked for 3 s (the warm-up) after the stream started: after t_eff
    t_req = rig.core._mode_requested_s
    assert t_req is not None and t_req > t_eff + 1.0
    rig.heartbeat("OFFBOARD")
    assert rig.core.state is ControlState.ACTIVE
    assert rig.core.active_plan_start_s == pytest.approx(t_req)
    step = rig.core.on_setpoint_timer(rig.t)
    (sp,) = [o for o in step if isinstance(o, SendSetpoint)]
    # hand computation: (rig.t - t_req) <= 0.3 s into the plan at <= 3 m/s^2 is under 0.15 m from the start
    assert math.hypot(sp.position_ned_m[0] - 20.0, sp.position_ned_m[1] + 10.0) < 0.15
