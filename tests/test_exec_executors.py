"""The executors as pure functions: what each sends for a plan and a vehicle state, against hand-computed answers
and the autopilots' documented reading of it (PX4 path mode, ArduPlane GUIDED commands)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from companion.dynamics import DEFAULT_THESIS_LIMITS, VehicleLimits
from companion.service._events import SendCommand, SendCommandInt, SendSetpoint
from companion.service._executors import (
    ArduPlaneHeadingExecutor,
    ExecInput,
    LinkTarget,
    Px4FixedWingExecutor,
    TimeExecutor,
    executor_for,
    planning_limits,
)
from companion.service._executors._arduplane import GUIDED_P_RAD_PER_RAD, course_command_rad, global_from_local
from companion.service._executors._path import PathPoint
from companion.service._schedule import ArcSegment, CircleHold, PlanSegment, Schedule
from companion.service._vehicle import VehicleState

LINK = LinkTarget(1, 1, 0)
HOME = (47.0, 8.0, 400.0)


def straight_plan(t0: float = 10.0, speed: float = 20.0, n: int = 20) -> PlanSegment:
    """North from (0, 0) at ``speed`` for ``n`` s, at 100 m altitude."""
    t = np.arange(n + 1, dtype=float)
    p = np.stack([speed * t, np.zeros(n + 1)], axis=1)
    v = np.tile([speed, 0.0], (n + 1, 1))
    return PlanSegment(t0, t, p, v, np.zeros((n + 1, 2)), -100.0)


def schedule_of(seg: PlanSegment, *, radius: float = 500.0, direction: str = "cw") -> Schedule:
    end = seg.p_ne_m[-1]
    centre = (float(end[0]), float(end[1]) + (radius if direction == "cw" else -radius))
    phase = math.atan2(end[1] - centre[1], end[0] - centre[0])
    hold = CircleHold(seg.t_end_s, centre, radius, direction, phase, 20.0, 20.0, 0.5, -100.0)
    pre = ArcSegment(0.0, (-200.0, 0.0), (20.0, 0.0), 0.0, -100.0)
    return Schedule((0.0, seg.t0_s, seg.t_end_s), (pre, seg, hold))


def vehicle(n: float, e: float, vn: float = 20.0, ve: float = 0.0) -> VehicleState:
    return VehicleState(
        system_id=1,
        flavor="px4",
        kind="plane",
        armed=True,
        position_ned_m=(n, e, -100.0),
        velocity_ned_mps=(vn, ve, 0.0),
        position_s=0.0,
        home=HOME,
    )


def inp(sched: Schedule, t: float, v: VehicleState, active: bool = True) -> ExecInput:
    return ExecInput(t, sched, v, LINK, active=active)


# ------------------------------------------------------------------------------------------------ time


def test_time_executor_streams_the_clock_setpoint_with_pos_vel_acc() -> None:
    sched = schedule_of(straight_plan())
    step = TimeExecutor().step(inp(sched, 15.0, vehicle(30.0, 2.0)), None)
    (cmd,) = step.commands
    assert isinstance(cmd, SendSetpoint) and cmd.type_mask == 0x0C00
    assert cmd.position_ned_m == pytest.approx((100.0, 0.0, -100.0))  # 5 s into the plan at 20 m/s
    assert step.progress.arc_m == pytest.approx(100.0)  # the clock's idea of progress
    assert step.progress.cross_track_m == pytest.approx(2.0)
    assert not step.progress.arrived
    assert TimeExecutor().step(inp(sched, 30.0, vehicle(30.0, 2.0)), step.state).progress.arrived


# ------------------------------------------------------------------------------------------------ PX4 fixed-wing


def test_px4_setpoint_is_the_aircrafts_projection_not_the_clock() -> None:
    sched = schedule_of(straight_plan())
    # 5 s into the plan the clock is at 100 m; the (slow) aircraft is at 60 m, 4 m right of the path
    step = Px4FixedWingExecutor().step(inp(sched, 15.0, vehicle(60.0, 4.0)), None)
    (cmd,) = step.commands
    assert isinstance(cmd, SendSetpoint) and cmd.type_mask == 0x0C00
    assert cmd.position_ned_m == pytest.approx((60.0, 0.0, -100.0))
    assert cmd.velocity_ned_mps == pytest.approx((20.0, 0.0, 0.0))
    assert cmd.accel_ned_mps2 == pytest.approx((0.0, 0.0, 0.0))
    assert step.progress.arc_m == pytest.approx(60.0) and step.progress.cross_track_m == pytest.approx(4.0)
    assert step.reference.position_ned_m == cmd.position_ned_m


def px4_turn_radius(vel: tuple[float, ...], acc: tuple[float, ...]) -> float:
    """PX4's reading of an offboard velocity + acceleration (FixedWingModeManager.cpp): the signed radius
    ``-(v_hat x a_n_hat) |v|^2 / |a_n|`` from the acceleration normal to the velocity."""
    v = np.array(vel[:2])
    a = np.array(acc[:2])
    vh = v / np.linalg.norm(v)
    an = a - a.dot(vh) * vh
    direction = -(vh[0] * an[1] - vh[1] * an[0]) / np.linalg.norm(an)
    return float(direction * v.dot(v) / np.linalg.norm(an))


def test_px4_recovers_the_circles_radius_from_the_setpoint_on_the_circle() -> None:
    sched = schedule_of(straight_plan(), radius=500.0, direction="cw")
    ex = Px4FixedWingExecutor()
    st = None
    for t, n in ((15.0, 200.0), (29.0, 399.8), (31.0, 400.0)):  # the transfer ends at (400, 0)
        step = ex.step(inp(sched, t, vehicle(n, 0.0)), st)
        st = step.state
    assert step.progress.on_circle
    # 0.1 rad further round the cw circle centred (400, 500) (phase -90 deg at the end), 12 m outside it
    phi = -math.pi / 2 + 0.1
    step = ex.step(inp(sched, 33.0, vehicle(400.0 + 512.0 * math.cos(phi), 500.0 + 512.0 * math.sin(phi))), st)
    (cmd,) = step.commands
    assert cmd.position_ned_m[:2] == pytest.approx((400.0 + 500.0 * math.cos(phi), 500.0 + 500.0 * math.sin(phi)))
    assert cmd.velocity_ned_mps[:2] == pytest.approx((-20.0 * math.sin(phi), 20.0 * math.cos(phi)))  # cw tangent
    assert abs(px4_turn_radius(cmd.velocity_ned_mps, cmd.accel_ned_mps2)) == pytest.approx(500.0)
    assert step.progress.cross_track_m == pytest.approx(-12.0)  # outside a cw circle: left of the track
    assert not step.progress.arrived  # arrival tolerance 10 m


def test_px4_lookahead_sends_position_only_further_along() -> None:
    sched = schedule_of(straight_plan())
    step = Px4FixedWingExecutor(strategy="lookahead", lookahead_m=60.0).step(inp(sched, 15.0, vehicle(60.0, 4.0)), None)
    (cmd,) = step.commands
    assert cmd.type_mask == 0x0DF8  # waypoint mode: PX4 flies straight at the point
    assert cmd.position_ned_m == pytest.approx((120.0, 0.0, -100.0))
    with pytest.raises(ValueError, match="strategy"):
        Px4FixedWingExecutor(strategy="clock")


def test_px4_before_the_plan_takes_effect_streams_the_predicted_arc() -> None:
    sched = schedule_of(straight_plan(t0=10.0))
    step = Px4FixedWingExecutor().step(inp(sched, 5.0, vehicle(-100.0, 0.0)), None)
    (cmd,) = step.commands
    assert cmd.position_ned_m == pytest.approx((-100.0, 0.0, -100.0))  # (-200, 0) + 5 s * 20 m/s
    assert step.state is None


def test_arrived_is_on_the_circle_not_when_the_clock_ran_out() -> None:
    sched = schedule_of(straight_plan())
    ex = Px4FixedWingExecutor()
    late = ex.step(inp(sched, 40.0, vehicle(300.0, 0.0)), None)  # the plan's clock ended at 30 s
    assert not late.progress.arrived and not late.progress.on_circle
    st = late.state
    for n in (399.9, 400.5):
        step = ex.step(inp(sched, 45.0, vehicle(n, 0.0)), st)
        st = step.state
    assert step.progress.on_circle and step.progress.arrived
    far = ex.step(inp(sched, 46.0, vehicle(400.0, -30.0)), st)  # 30 m outside: on the circle's branch, not there
    assert far.progress.on_circle and not far.progress.arrived


def test_a_new_plan_restarts_the_progress() -> None:
    sched = schedule_of(straight_plan())
    ex = Px4FixedWingExecutor()
    s1 = ex.step(inp(sched, 25.0, vehicle(300.0, 0.0)), None)
    new = dataclasses.replace(straight_plan(t0=26.0), p_ne_m=straight_plan().p_ne_m + np.array([300.0, 0.0]))
    sched2 = sched.splice(26.0, (26.0, new), (new.t_end_s, sched.segments[2]))
    s2 = ex.step(inp(sched2, 26.5, vehicle(310.0, 0.0)), s1.state)
    assert s2.progress.arc_m == pytest.approx(10.0)


# ------------------------------------------------------------------------------------------------ ArduPlane


def test_course_law_by_hand() -> None:
    on = PathPoint(0.0, (0.0, 0.0), (1.0, 0.0), 0.0, 20.0, 0.0)
    assert course_command_rad(on, speed_mps=20.0, lookahead_m=100.0) == pytest.approx(0.0)
    right = dataclasses.replace(on, cross_track_m=100.0)  # 100 m right of a northbound path: 45 deg left
    assert math.degrees(course_command_rad(right, speed_mps=20.0, lookahead_m=100.0)) == pytest.approx(315.0)
    east = dataclasses.replace(on, tangent_ne=(0.0, 1.0), kappa_inv_m=1.0 / 500.0)
    # bank for 20 m/s on 500 m: atan(400 / 500 / 9.80665) = 4.663 deg; GUIDED_P 50 deg/rad -> lead 5.344 deg
    lead = math.degrees(course_command_rad(east, speed_mps=20.0, lookahead_m=100.0)) - 90.0
    assert lead == pytest.approx(math.degrees(math.atan(400.0 / 500.0 / 9.80665)) / 50.0 * 57.29578, rel=1e-4)
    assert lead == pytest.approx(5.344, abs=1e-3)
    assert math.isclose(GUIDED_P_RAD_PER_RAD, 0.872665, rel_tol=1e-6)


def test_arduplane_sends_nothing_until_guided_then_speed_and_heading_at_5_hz() -> None:
    sched = schedule_of(straight_plan())
    ex = ArduPlaneHeadingExecutor(accel_limit_mps2=3.0)
    v = dataclasses.replace(vehicle(60.0, 0.0), flavor="ardupilot")
    quiet = ex.step(inp(sched, 15.0, v, active=False), None)
    assert quiet.commands == ()
    first = ex.step(inp(sched, 15.0, v), quiet.state)
    speed, heading = first.commands
    assert isinstance(speed, SendCommandInt) and speed.command == 43000 and speed.params[:2] == (0.0, 20.0)
    assert isinstance(heading, SendCommandInt) and heading.command == 43002
    assert heading.params == (0.0, pytest.approx(0.0), 3.0, 0.0)  # course over ground, north, accel limit
    ticks = [ex.step(inp(sched, 15.0 + 0.05 * k, v), first.state).commands for k in range(1, 4)]
    assert ticks == [(), (), ()]
    later = ex.step(inp(sched, 15.2, v), first.state)
    assert [c.command for c in later.commands] == [43002]  # 5 Hz; the speed is sent once


def test_arduplane_takes_control_with_a_reposition_to_the_safe_loiter_and_hands_back() -> None:
    sched = schedule_of(straight_plan(), radius=500.0, direction="ccw")  # centre (400, -500)
    ex = ArduPlaneHeadingExecutor()
    v = dataclasses.replace(vehicle(60.0, 0.0), flavor="ardupilot")
    rep = ex.mode_command(inp(sched, 15.0, v), offboard=True)
    assert isinstance(rep, SendCommandInt) and rep.command == 192 and rep.frame == 6
    assert rep.params == (-1.0, 1.0, 500.0, 1.0)  # change mode, radius, ccw (ArduPlane: param4 != 0)
    lat, lon = global_from_local(HOME, 400.0, -500.0)
    assert (rep.x, rep.y, rep.z) == (round(lat * 1e7), round(lon * 1e7), 100.0)
    # 400 m north of 47 N is 0.0035933 deg; 500 m west at cos(47 deg) is 0.0065865 deg
    assert lat - HOME[0] == pytest.approx(400.0 / 6_378_137.0 * 180.0 / math.pi)
    assert lon - HOME[1] == pytest.approx(-500.0 / (6_378_137.0 * math.cos(math.radians(47.0))) * 180.0 / math.pi)
    (clear,) = ex.release(inp(sched, 15.0, v))
    assert clear.command == 43002 and clear.params[:2] == (2.0, 0.0)  # heading type 2; param2 in [0, 360)
    loiter = ex.mode_command(inp(sched, 15.0, v), offboard=False)
    assert isinstance(loiter, SendCommand) and loiter.command == 176 and loiter.params[1] == 12.0


# ------------------------------------------------------------------------------------------------ choice, limits


def test_each_flavour_and_kind_gets_its_executor() -> None:
    lim = DEFAULT_THESIS_LIMITS
    assert isinstance(executor_for("px4", "copter", limits=lim), TimeExecutor)
    assert isinstance(executor_for("ardupilot", "copter", limits=lim), TimeExecutor)
    assert isinstance(executor_for("px4", "plane", limits=lim), Px4FixedWingExecutor)
    ap = executor_for("ardupilot", "plane", limits=lim)
    assert isinstance(ap, ArduPlaneHeadingExecutor) and ap.accel_limit_mps2 == 3.0


def test_fixed_wings_are_planned_at_the_speed_they_will_fly() -> None:
    lim = DEFAULT_THESIS_LIMITS  # 20 .. 30 m/s
    plane, v = planning_limits(lim, flavor="px4", kind="plane", cruise_mps=22.0)
    assert v == 22.0 and (plane.v_min_mps, plane.v_max_mps) == (21.5, 22.5)
    assert plane.r_min_m == lim.r_min_m and plane.accel_body_y_mps2 == lim.accel_body_y_mps2
    slow, v = planning_limits(lim, flavor="px4", kind="plane", cruise_mps=15.0)  # trim below v_min: v_min
    assert v == 20.0 and (slow.v_min_mps, slow.v_max_mps) == (20.0, 20.5)
    _, v = planning_limits(lim, flavor="ardupilot", kind="plane", cruise_mps=None)
    assert v == 20.0
    copter = VehicleLimits(
        v_min_mps=0.0, v_max_mps=10.0, accel_body_x_mps2=(-2, 2), accel_body_y_mps2=(-2, 2), r_min_m=0.0
    )
    assert planning_limits(copter, flavor="px4", kind="copter", cruise_mps=5.0) == (copter, None)


def test_a_replan_starts_where_the_aircraft_will_be_not_where_the_clock_is() -> None:
    sched = schedule_of(straight_plan())
    ex = Px4FixedWingExecutor()
    step = ex.step(inp(sched, 15.0, vehicle(60.0, 3.0, vn=16.0)), None)  # slow: 60 m where the clock says 100 m
    start = ex.replan_start(inp(sched, 15.0, vehicle(60.0, 3.0, vn=16.0)), step.state, 20.0)
    assert start is not None
    assert start.position_ned_m == pytest.approx((60.0 + 16.0 * 5.0, 0.0, -100.0))  # (the clock: 200 m)
    assert start.velocity_ned_mps == pytest.approx((16.0, 0.0, 0.0))
    ap = ArduPlaneHeadingExecutor()
    st = ap.step(inp(sched, 15.0, vehicle(60.0, 3.0, vn=16.0)), None).state
    assert ap.replan_start(inp(sched, 15.0, vehicle(60.0, 3.0, vn=16.0)), st, 20.0) == start
