"""The sans-I/O core, driven by scripted events and a hand-held clock (no sockets, no processes)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.baselines import plan_dubins as _plan_dubins
from companion.dynamics import DEFAULT_THESIS_LIMITS
from companion.modes import custom_mode
from companion.planner import Plan
from companion.service import CompanionCore, ControlState, ServiceConfig
from companion.service._core import Log, StartPlanning
from companion.service._events import (
    CommandAckIn,
    CommandRequest,
    ExtendedSysState,
    FollowTarget,
    Heartbeat,
    HomePosition,
    LocalPosition,
    SendCommand,
    SendCommandAck,
    SendSetpoint,
    SendStatusText,
)

HOME = (47.0, 8.0, 400.0)
R = 500.0
V = 20.0


def plan_dubins(scenario):  # type: ignore[no-untyped-def]
    """The shortest path to the circle flown at the start speed (put into [v_min, v_max]): a millisecond stand-in
    for the optimiser, continuous in velocity with the vehicle at the splice."""
    lim = scenario.limits
    speed = min(max(scenario.start.speed_mps, lim.v_min_mps), lim.v_max_mps)
    return _plan_dubins(scenario, sample_dt_s=0.5, speed_mps=speed)


class Rig:
    """A vehicle flying a ccw circle of 500 m about the origin at 20 m/s, and a core watching it."""

    def __init__(
        self, *, flavor: str = "px4", kind: str = "plane", armed: bool = True, landed: int = 2, **cfg: object
    ) -> None:
        base = dict(limits=DEFAULT_THESIS_LIMITS, speedup=1.0, latency_min_s=2.0, expected_solve_s=0.1)
        base.update(cfg)
        self.core = CompanionCore(ServiceConfig(**base))  # type: ignore[arg-type]
        self.flavor, self.kind, self.armed = flavor, kind, armed
        self.t = 0.0
        self.mode = "AUTO.LOITER" if flavor == "px4" else "LOITER"
        self.out: list = []  # type: ignore[type-arg]
        self.feed(HomePosition(1, *HOME))
        self.heartbeat()
        self.feed(HomePosition(1, *HOME))
        self.feed(ExtendedSysState(1, landed))
        self.position()

    def feed(self, ev: object) -> list:  # type: ignore[type-arg]
        got = self.core.handle(ev, self.t)  # type: ignore[arg-type]
        self.out += got
        return got

    def heartbeat(self, mode: str | None = None) -> list:  # type: ignore[type-arg]
        if mode is not None:
            self.mode = mode
        ap = 12 if self.flavor == "px4" else 3
        mav_type = 1 if self.kind == "plane" else 2
        base = 1 | (128 if self.armed else 0)
        return self.feed(Heartbeat(1, 1, mav_type, ap, base, custom_mode(self.flavor, self.kind, self.mode), 4))

    def truth(self, t: float) -> tuple[tuple[float, float], tuple[float, float]]:
        phi = -V / R * t  # ccw: the phase (from north towards east) decreases
        return (R * math.cos(phi), R * math.sin(phi)), (V * math.sin(phi), -V * math.cos(phi))

    def position(self) -> list:  # type: ignore[type-arg]
        (n, e), (vn, ve) = self.truth(self.t)
        return self.feed(LocalPosition(1, int(self.t * 1000), (n, e, -100.0), (vn, ve, 0.0)))

    def run(self, seconds: float, *, dt: float = 0.05, positions: bool = True, heartbeats: bool = True) -> list:  # type: ignore[type-arg]
        got: list = []  # type: ignore[type-arg]
        end = self.t + seconds
        while self.t < end - 1e-9:
            self.t = round(self.t + dt, 6)
            if positions:
                got += self.position()
            if heartbeats and abs(self.t - round(self.t)) < 1e-6:
                got += self.heartbeat()
            step = self.core.on_setpoint_timer(self.t)
            got += step
            self.out += step
        return got

    def orbit(
        self,
        *,
        radius: float = 500.0,
        speed: float = 20.0,
        source: int = 255,
        frame: int | None = 1,
        x: int = 0,
        y: int = 15_000_000,
        either: bool = True,
        target_component: int = 191,
    ) -> list:  # type: ignore[type-arg]
        params = (radius, speed, 0.0, -1.0 if either else 0.0, float(x), float(y), -100.0)
        return self.feed(CommandRequest(source, 190, 1, target_component, 34, params, frame=frame, x=x, y=y))

    def solve(self, planner=plan_dubins) -> list:  # type: ignore[no-untyped-def,type-arg]
        job = next(o for o in reversed(self.out) if isinstance(o, StartPlanning))
        got = self.core.plan_done(job.plan_id, planner(job.scenario), self.t, solve_wall_s=0.01)
        self.out += got
        return got

    def take_control(self) -> None:
        self.orbit()
        self.run(0.5)
        self.solve()
        self.run(1.5)  # stream first ...
        cmd = next(o for o in self.out if isinstance(o, SendCommand) and o.command == 176)
        assert cmd.params[1] == (6.0 if self.flavor == "px4" else 4.0)
        self.heartbeat("OFFBOARD" if self.flavor == "px4" else "GUIDED")
        assert self.core.state is ControlState.ACTIVE


def acks(out: list) -> list[SendCommandAck]:  # type: ignore[type-arg]
    return [o for o in out if isinstance(o, SendCommandAck)]


def texts(out: list) -> str:  # type: ignore[type-arg]
    return " | ".join(o.text for o in out if isinstance(o, SendStatusText))


def setpoints(out: list) -> list[SendSetpoint]:  # type: ignore[type-arg]
    return [o for o in out if isinstance(o, SendSetpoint)]


# ------------------------------------------------------------------------------------------------ refusals


@pytest.mark.parametrize(
    ("rig", "orbit", "result", "reason"),
    [
        ({"armed": False}, {}, 2, "disarmed"),
        ({"landed": 1}, {}, 2, "landed"),
        ({}, {"source": 42}, 2, "sender 42 not allowed"),
        ({}, {"radius": 300.0}, 2, "below turn radius"),
        ({}, {"radius": math.nan}, 2, "finite"),
        ({}, {"speed": 45.0}, 2, "speed"),
        ({}, {"speed": math.inf}, 2, "speed"),
        ({}, {"frame": 7}, 3, "frame"),
        ({}, {"x": 0x7FFFFFFF}, 2, "centre"),
        ({}, {"y": 200_000_000}, 2, "fence"),
    ],
)
def test_bad_requests_are_refused_with_a_reason(rig: dict, orbit: dict, result: int, reason: str) -> None:  # type: ignore[type-arg]
    r = Rig(**rig)
    out = r.orbit(**orbit)
    assert [a.result for a in acks(out)] == [result]
    assert reason in texts(out)
    assert r.core.state is ControlState.IDLE
    assert not any(isinstance(o, StartPlanning) for o in out)
    assert setpoints(r.run(2.0)) == []


def test_global_centre_needs_home_and_converts_degrees() -> None:
    r = Rig()
    lat = HOME[0] + 1500.0 / 6_378_137.0 * 180 / math.pi  # 1500 m north
    out = r.feed(CommandRequest(255, 190, 1, 191, 34, (500.0, 20.0, 0, 0, lat, HOME[1], 100.0)))
    assert [a.result for a in acks(out)] == [0]
    assert r.core.request is not None
    assert r.core.request.centre_ne_m == pytest.approx((1500.0, 0.0), abs=0.01)


def test_commands_for_other_components_are_not_ours() -> None:
    r = Rig()
    assert r.orbit(target_component=1) == []
    assert r.feed(CommandRequest(255, 190, 1, 191, 400, (1, 0, 0, 0, 0, 0, 0))) != []  # ours but unsupported
    assert acks(r.out)[-1].result == 3


def test_nan_speed_means_the_default() -> None:
    r = Rig()
    out = r.orbit(speed=math.nan)
    assert acks(out)[0].result == 0
    assert r.core.request is not None and r.core.request.speed_mps == DEFAULT_THESIS_LIMITS.v_min_mps


# ------------------------------------------------------------------------------------------------ taking control


def test_latency_compensated_start_is_where_the_vehicle_will_be() -> None:
    r = Rig()
    r.run(3.0)  # let the turn-rate estimate settle
    out = r.orbit()
    job = next(o for o in out if isinstance(o, StartPlanning))
    assert job.t_effect_s - r.t == pytest.approx(r.core.latency_s())
    (n, e), (vn, ve) = r.truth(job.t_effect_s)
    s = job.scenario.start
    assert math.hypot(s.north_m - n, s.east_m - e) < 1.0
    assert math.hypot(s.v_north_mps - vn, s.v_east_mps - ve) < 0.1


def test_px4_streams_first_then_asks_offboard_and_trusts_only_the_heartbeat() -> None:
    r = Rig()
    r.orbit()
    assert setpoints(r.run(0.5)) == []  # planning: nothing streamed yet
    r.solve()
    first = r.run(1.0)
    assert len(setpoints(first)) == 20
    assert not any(isinstance(o, SendCommand) and o.command == 176 for o in first)  # not before the warm-up
    later = r.run(0.5)
    cmd = [o for o in later if isinstance(o, SendCommand) and o.command == 176]
    assert len(cmd) == 1 and cmd[0].params[:3] == (129.0, 6.0, 0.0)  # custom | armed, OFFBOARD
    # the ACK alone changes nothing ...
    r.feed(CommandAckIn(1, 176, 0, 1, 1, 191))  # the autopilot accepts our OFFBOARD request
    assert r.core.state is ControlState.STARTING
    # ... and without the HEARTBEAT showing OFFBOARD we give up and stop streaming
    r.run(4.0)
    assert r.core.state is ControlState.IDLE
    assert "did not enter OFFBOARD" in texts(r.out)
    assert setpoints(r.run(1.0)) == []


def test_setpoints_use_pos_vel_acc_type_mask_and_are_continuous() -> None:
    r = Rig()
    r.take_control()
    sps = setpoints(r.run(60.0))
    assert {s.type_mask for s in sps} == {0x0C00}
    p = np.array([s.position_ned_m for s in sps])
    v = np.array([s.velocity_ned_mps for s in sps])
    assert np.max(np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1)) < 30.0 * 0.05 * 1.2
    assert np.max(np.linalg.norm(np.diff(v[:, :2], axis=0), axis=1)) < 3.0 * 0.05 * 1.5 + 1e-3


def test_ardupilot_copter_guided_with_the_same_mask() -> None:
    limits = dataclasses.replace(DEFAULT_THESIS_LIMITS)
    r = Rig(flavor="ardupilot", kind="copter", limits=limits)
    r.take_control()
    assert {s.type_mask for s in setpoints(r.run(1.0))} == {0x0C00}


# ------------------------------------------------------------------------------------------------ letting go


def test_pilot_mode_change_stops_at_once_and_never_resumes() -> None:
    r = Rig()
    r.take_control()
    r.run(1.0)
    out = r.heartbeat("POSCTL")
    assert r.core.state is ControlState.IDLE
    assert "mode changed to POSCTL" in texts(out)
    assert not any(isinstance(o, SendCommand) and o.command == 176 for o in out)  # never fights the pilot
    assert setpoints(r.run(0.05)) == []  # the very next tick sends nothing
    r.heartbeat("OFFBOARD")  # even if the vehicle goes back to OFFBOARD on its own
    assert setpoints(r.run(2.0)) == []
    assert r.core.state is ControlState.IDLE


def test_someone_elses_accepted_mode_command_stops_us_before_the_heartbeat_does() -> None:
    r = Rig()
    r.take_control()
    assert r.feed(CommandAckIn(1, 176, 0, 1, 1, 191)) == []  # the ack of our own OFFBOARD request
    assert r.feed(CommandAckIn(1, 176, 4, 1, 255, 190)) == []  # refused: nothing changed
    assert r.core.state is ControlState.ACTIVE
    out = r.feed(CommandAckIn(1, 176, 0, 1, 255, 190))  # the GCS's mode change accepted
    assert r.core.state is ControlState.IDLE
    assert "companion idle" in texts(out)
    assert setpoints(r.run(1.0)) == []


@pytest.mark.parametrize("what", ["position", "heartbeat"])
def test_link_loss_stops_streaming_and_does_not_resume(what: str) -> None:
    r = Rig()
    r.take_control()
    lost = r.run(4.0, positions=what != "position", heartbeats=what != "heartbeat")
    assert r.core.state is ControlState.IDLE
    assert f"{what} stale" in texts(lost)
    limit = r.core.cfg.position_timeout_s if what == "position" else r.core.cfg.heartbeat_timeout_s
    assert len(setpoints(lost)) <= (limit + 0.05) / 0.05 + 1  # streaming stopped within the timeout
    assert setpoints(r.run(3.0)) == []  # the link is back: still idle until a new request
    r.orbit()
    assert r.core.state is ControlState.PLANNING


def test_disarm_while_in_control_goes_idle() -> None:
    r = Rig()
    r.take_control()
    r.armed = False
    r.heartbeat()
    assert r.core.state is ControlState.IDLE


def test_stop_request_and_sigterm_ask_the_autopilot_to_hold() -> None:
    r = Rig()
    r.take_control()
    out = r.feed(CommandRequest(255, 190, 1, 191, 193, (0, 0, 0, 0, 0, 0, 0)))
    hold = [o for o in out if isinstance(o, SendCommand) and o.command == 176]
    assert hold and hold[0].params[1:3] == (4.0, 3.0)  # AUTO.LOITER
    assert r.core.state is ControlState.IDLE
    r.take_control()
    out = r.core.stop(r.t, "SIGTERM")
    assert [o.params[1] for o in out if isinstance(o, SendCommand)] == [4.0]
    assert r.core.stop(r.t, "SIGTERM")[0].text.endswith("already idle")  # idempotent


# ------------------------------------------------------------------------------------------------ plans


def _infeasible(scenario: object) -> Plan:
    return Plan(id="x", status="infeasible", cost_kind="distance", message="no transfer within the limits")


def test_infeasible_plan_keeps_the_safe_behaviour_and_says_why() -> None:
    r = Rig()
    r.orbit()
    out = r.solve(_infeasible)
    assert r.core.state is ControlState.IDLE
    assert "plan infeasible: no transfer" in texts(out)  # STATUSTEXT (50 characters) ...
    assert any(isinstance(o, Log) and "no transfer within the limits" in o.text for o in out)  # ... and the log
    assert setpoints(r.run(1.0)) == []
    # while in control: keep holding the old circle
    r.take_control()
    r.run(60.0)
    before = setpoints(r.run(0.05))[-1]
    r.orbit(y=16_000_000)
    r.solve(_infeasible)
    assert r.core.state is ControlState.ACTIVE
    after = setpoints(r.run(0.05))[-1]
    assert math.dist(before.position_ned_m, after.position_ned_m) < 2.0


def test_unsafe_setpoint_is_never_sent() -> None:
    r = Rig()

    def nan_plan(scenario):  # type: ignore[no-untyped-def]
        p = plan_dubins(scenario)
        assert p.samples is not None
        p.samples.north_m[5:] = math.nan
        return p

    r.orbit()
    r.run(0.5)
    r.solve(nan_plan)
    out = r.run(20.0)
    assert all(all(math.isfinite(x) for x in s.position_ned_m) for s in setpoints(out))
    assert r.core.state is ControlState.IDLE
    assert "not finite" in texts(out)


def test_late_plan_is_replanned_not_spliced_in_the_past() -> None:
    r = Rig()
    r.orbit()
    r.run(r.core.latency_s() + 1.0)
    out = r.solve()
    assert r.core.state is ControlState.PLANNING
    assert any(isinstance(o, Log) and "late" in o.text for o in out)
    assert any(isinstance(o, StartPlanning) for o in out)


def test_follow_target_replans_and_the_splice_has_no_jump() -> None:
    # the time-indexed stream (a multicopter's executor) is continuous across a splice; a fixed-wing's
    # path-indexed stream follows the aircraft instead (tests/test_exec_*.py)
    r = Rig(kind="copter", replan_period_s=10.0, centre_moved_m=50.0)
    r.take_control()
    r.run(30.0)
    lat = HOME[0] + 100.0 / 6_378_137.0 * 180 / math.pi  # the target is 100 m north of the circle's centre
    lon = HOME[1] + 1500.0 / (6_378_137.0 * math.cos(math.radians(HOME[0]))) * 180 / math.pi
    r.feed(FollowTarget(255, 0, lat, lon, 400.0, (0.0, 0.0, 0.0)))
    out = r.run(0.05)
    jobs = [o for o in out if isinstance(o, StartPlanning)]
    assert len(jobs) == 1 and "moved 100 m" in jobs[0].reason
    assert jobs[0].scenario.circle.north_m == pytest.approx(100.0, abs=0.5)
    r.solve()
    sps = setpoints(r.run(r.core.latency_s() + 5.0))
    p = np.array([s.position_ned_m for s in sps])
    v = np.array([s.velocity_ned_mps for s in sps])
    assert np.max(np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1)) < 30.0 * 0.05 * 1.2
    assert np.max(np.linalg.norm(np.diff(v[:, :2], axis=0), axis=1)) < 0.5
    # then periodic replans while the target keeps reporting
    for _ in range(3):
        r.feed(FollowTarget(255, 0, lat, lon, 400.0, (0.0, 0.0, 0.0)))
        r.run(5.0)
    assert r.core.stats.replans >= 1
    assert sum(isinstance(o, StartPlanning) and o.reason == "periodic replan" for o in r.out) >= 1


def _raise_scenario_error(scenario: object) -> Plan:
    from companion.errors import ScenarioError

    raise ScenarioError("start", "speed 19.99 m/s is outside the limits")


def test_worker_failures_come_back_as_picklable_text() -> None:
    import pickle

    from companion.service import _worker

    result, _ = _worker.solve(f"{__name__}:_raise_scenario_error", None)
    back = pickle.loads(pickle.dumps(result))  # a raw ScenarioError would not survive this (two-argument init)
    assert isinstance(back, _worker.PlanFailure)
    assert str(back) == "ScenarioError: start: speed 19.99 m/s is outside the limits"


def test_a_start_a_hair_below_v_min_is_put_on_the_bound() -> None:
    r = Rig()
    r.run(3.0)
    r.feed(LocalPosition(1, int(r.t * 1000), (500.0, 0.0, -100.0), (0.0, -19.9, 0.0)))
    job = next(o for o in r.orbit() if isinstance(o, StartPlanning))
    assert job.scenario.start.speed_mps == pytest.approx(20.0)


_floats = st.floats(allow_nan=True, allow_infinity=True, width=32)


@settings(max_examples=150, deadline=None)
@given(
    params=st.tuples(*([_floats] * 7)),
    frame=st.one_of(st.none(), st.integers(0, 20)),
    x=st.integers(-(2**31), 2**31 - 1),
    y=st.integers(-(2**31), 2**31 - 1),
    source=st.integers(0, 255),
    command=st.sampled_from([34, 193, 176, 400, 0, 65535]),
)
def test_no_request_crashes_the_core_and_every_one_is_answered(params, frame, x, y, source, command) -> None:  # type: ignore[no-untyped-def]
    r = Rig()
    out = r.feed(CommandRequest(source, 190, 1, 191, command, params, frame=frame, x=x, y=y))
    assert len(acks(out)) == 1
    if acks(out)[0].result != 0:
        assert r.core.state is ControlState.IDLE and texts(out)
    # and whatever was accepted streams only checked, finite setpoints
    for s in setpoints(r.run(0.5)):
        assert all(math.isfinite(v) for v in s.position_ned_m + s.velocity_ned_mps + s.accel_ned_mps2)


@settings(max_examples=60, deadline=None)
@given(
    pos=st.tuples(*([_floats] * 3)),
    vel=st.tuples(*([_floats] * 3)),
    mode=st.integers(0, 2**32 - 1),
    base=st.integers(0, 255),
    landed=st.integers(0, 255),
)
def test_no_vehicle_message_crashes_the_core(pos, vel, mode, base, landed) -> None:  # type: ignore[no-untyped-def]
    r = Rig()
    r.take_control()
    r.feed(LocalPosition(1, 0, pos, vel))
    r.feed(Heartbeat(1, 1, 1, 12, base, mode, 4))
    r.feed(ExtendedSysState(1, landed))
    for s in setpoints(r.run(0.3)):
        assert all(math.isfinite(v) for v in s.position_ned_m + s.velocity_ned_mps + s.accel_ned_mps2)
