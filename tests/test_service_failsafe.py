"""The divergence failsafe and "arrived on the circle", on the sans-I/O core with a vehicle that follows the
setpoints it is sent (perfectly, late, or off by a chosen offset) and a hand-held clock.

Expected behaviour (issue 10 row 6): PX4 kept receiving setpoints for minutes from a companion whose vehicle had
sunk 367 m from them, and the companion logged "arrived on the circle" 260 m off the circle. With the failsafe a
vehicle further than ``cross_track_max_m`` from the streamed path (or ``altitude_error_max_m`` from its altitude)
for ``divergence_time_s`` is handed back to the autopilot's hold (PX4 AUTO.LOITER: DO_SET_MODE main 4, sub 3)
and the companion goes idle; a vehicle that is only *late* along the path (a real multicopter runs ~1 s behind
timed setpoints) is not diverging.
"""

from __future__ import annotations

import math

import pytest
from test_service_core import Rig, texts

from companion.service import ControlState
from companion.service._events import LocalPosition, SendCommand, SendSetpoint


class FollowingRig(Rig):
    """Before control the vehicle loiters (the base rig's circle); once setpoints flow it is where the setpoint
    of ``lag_s`` ago put it, plus ``cross_m`` to the right of its velocity, plus ``offset_ned_m``."""

    def __init__(self, **cfg: object) -> None:
        self.sent: list[tuple[float, SendSetpoint]] = []
        self.lag_s = 0.0
        self.cross_m = 0.0
        self.offset_ned_m = (0.0, 0.0, 0.0)
        super().__init__(**cfg)

    def feed(self, ev: object) -> list:  # type: ignore[type-arg]
        got = super().feed(ev)
        self._keep(got)
        return got

    def _keep(self, got: list) -> None:  # type: ignore[type-arg]
        self.sent += [(self.t, o) for o in got if isinstance(o, SendSetpoint)]

    def position(self) -> list:  # type: ignore[type-arg]
        if self.core.state is not ControlState.ACTIVE or not self.sent:
            return super().position()
        t_want = self.t - self.lag_s
        sp = next((o for t, o in reversed(self.sent) if t <= t_want + 1e-9), self.sent[0][1])
        vn, ve, _ = sp.velocity_ned_mps
        speed = math.hypot(vn, ve) or 1.0
        right = (-ve / speed * self.cross_m, vn / speed * self.cross_m, 0.0)
        p = tuple(a + b + c for a, b, c in zip(sp.position_ned_m, self.offset_ned_m, right, strict=True))
        return self.feed(LocalPosition(1, int(self.t * 1000), p, sp.velocity_ned_mps))  # type: ignore[arg-type]


def _collect(rig: FollowingRig, seconds: float) -> list:  # type: ignore[type-arg]
    end = rig.t + seconds
    got: list = []  # type: ignore[type-arg]
    while rig.t < end - 1e-9:
        step = rig.run(0.05)
        rig._keep(step)
        got += step
    return got


def _holds(out: list) -> list[SendCommand]:  # type: ignore[type-arg]
    return [o for o in out if isinstance(o, SendCommand) and o.command == 176 and o.params[1:3] == (4.0, 3.0)]


def _in_control(**cfg: object) -> FollowingRig:
    # a PX4 copter: its executor is time-indexed (the setpoint is the plan at the time), so "the vehicle is where
    # the setpoint put it" is a vehicle that tracks perfectly (a fixed-wing executor indexes by where it is)
    rig = FollowingRig(kind="copter", **cfg)
    rig.take_control()
    _collect(rig, 5.0)
    assert rig.core.state is ControlState.ACTIVE
    assert rig.core.cross_track_m is not None and rig.core.cross_track_m < 1.0
    return rig


def test_vehicle_off_the_path_for_the_configured_time_is_handed_to_the_autopilots_hold() -> None:
    rig = _in_control(cross_track_max_m=50.0, divergence_time_s=3.0)
    rig.cross_m = 80.0  # 80 m to the right of every setpoint: 30 m beyond the limit
    out = _collect(rig, 2.5)
    assert rig.core.state is ControlState.ACTIVE, "2.5 s off the path is under divergence_time_s = 3 s"
    assert not _holds(out)
    out = _collect(rig, 1.0)
    assert rig.core.state is ControlState.IDLE
    assert len(_holds(out)) >= 1  # repeated every 0.5 s until the HEARTBEAT shows the hold (link branch)
    assert "off the path: hold" in texts(out)
    assert rig.core.stats.divergences == 1
    # idle means idle: no setpoint after the failsafe, and none later
    i = next(i for i, o in enumerate(out) if isinstance(o, SendCommand) and o.command == 176)
    assert not any(isinstance(o, SendSetpoint) for o in out[i:])
    assert not any(isinstance(o, SendSetpoint) for o in _collect(rig, 2.0))


def test_a_sinking_vehicle_trips_the_altitude_limit() -> None:
    rig = _in_control(altitude_error_max_m=20.0, divergence_time_s=2.0)
    rig.offset_ned_m = (0.0, 0.0, 30.0)  # 30 m below the setpoints (NED: down is +)
    out = _collect(rig, 2.5)
    assert rig.core.state is ControlState.IDLE
    assert len(_holds(out)) >= 1 and "altitude 30 m off: hold" in texts(out)


def test_a_short_excursion_resets_the_timer() -> None:
    rig = _in_control(cross_track_max_m=50.0, divergence_time_s=3.0)
    for _ in range(3):
        rig.cross_m = -60.0
        _collect(rig, 2.0)
        rig.cross_m = 0.0
        _collect(rig, 0.5)
    assert rig.core.state is ControlState.ACTIVE
    assert rig.core.stats.divergences == 0


def test_a_vehicle_that_is_only_late_along_the_path_is_not_diverging() -> None:
    # 3 s late at 20 m/s is 60 m from the timed setpoint, beyond cross_track_max_m, yet on the path
    rig = _in_control(cross_track_max_m=20.0, divergence_time_s=1.0)
    rig.lag_s = 3.0
    _collect(rig, 20.0)
    assert rig.core.state is ControlState.ACTIVE
    assert rig.core.cross_track_m is not None and rig.core.cross_track_m < 2.0


def _plan_end(rig: FollowingRig) -> float:
    assert rig.core.arrival_s is not None
    return rig.core.arrival_s


def test_arrived_only_when_the_vehicle_really_is_on_the_circle() -> None:
    rig = _in_control(cross_track_max_m=500.0, arrival_tolerance_m=10.0)
    t_end = _plan_end(rig)
    # the vehicle is 100 m outside everything it is sent (think: it sank, and the failsafe's limit is loose)
    rig.cross_m = 100.0
    out = _collect(rig, t_end - rig.t + 5.0)
    assert "arrived" not in texts(out)
    assert "plan ended" in texts(out) and "off the circle" in texts(out)
    assert rig.core.arrived_s is None
    rig.cross_m = 0.0
    out = _collect(rig, 1.0)
    assert "arrived on the circle" in texts(out)
    assert rig.core.arrived_s is not None and rig.core.arrived_s > t_end
    assert texts(_collect(rig, 3.0)).count("arrived") == 0  # said once


def test_on_the_circle_at_the_plans_end_arrives_at_once() -> None:
    rig = _in_control()
    t_end = _plan_end(rig)
    out = _collect(rig, t_end - rig.t + 0.2)
    assert "arrived on the circle" in texts(out) and "plan ended" not in texts(out)
    # (within a few 50 ms ticks: the rig's vehicle is where the previous tick's setpoint put it)
    assert rig.core.arrived_s is not None and rig.core.arrived_s == pytest.approx(t_end, abs=0.2)


@pytest.mark.parametrize("key", ["cross_track_max_m", "altitude_error_max_m", "arrival_tolerance_m"])
def test_failsafe_keys_are_validated(key: str) -> None:
    from companion.errors import ConfigError
    from companion.service._config import config_from_dict

    with pytest.raises(ConfigError, match=f"failsafe.{key}"):
        config_from_dict({"failsafe": {key: 0.0}})
    assert math.isclose(getattr(config_from_dict({"failsafe": {key: 10.0}}), key), 10.0)
