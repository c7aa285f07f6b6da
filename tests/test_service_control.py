"""Who flies the vehicle, before the autopilot shows our mode: what the service promises (docs/service.md, "Safety
behaviour"), checked through the core with a scripted vehicle.

The companion never streams without a plan and never takes a vehicle the pilot, the link or the ground took
back: a stop, a lost link or a landing while it is still planning or only starting to stream leaves it idle, and
nothing it planned is flown afterwards; a new request while it starts replaces the old one; a setpoint that fails
its check in control hands the vehicle back to the autopilot's hold. (These were the entries of the control table
that no test pinned down: ``tools/mutate_control.py`` found them.)
"""

from __future__ import annotations

import math

from test_service_core import Rig, plan_dubins, setpoints

from companion.service import ControlState
from companion.service._core import StartPlanning
from companion.service._events import CommandRequest, ExtendedSysState, SendCommand

STOP = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def _stop(r: Rig) -> list:  # type: ignore[type-arg]
    return r.feed(CommandRequest(255, 190, 1, 191, 193, STOP))


def _planning() -> Rig:
    r = Rig()
    r.orbit()
    r.run(0.2)
    assert r.core.state is ControlState.PLANNING
    return r


def _starting() -> Rig:
    r = _planning()
    r.solve()
    r.run(0.2)
    assert r.core.state is ControlState.STARTING and setpoints(r.run(0.2))
    return r


def _late_plan_is_not_flown(r: Rig) -> None:
    r.solve()  # the worker's answer arrives after all
    assert r.core.state is ControlState.IDLE
    assert setpoints(r.run(2.0)) == []


def test_a_stop_while_planning_leaves_the_vehicle_alone() -> None:
    r = _planning()
    out = _stop(r)
    assert r.core.state is ControlState.IDLE
    assert not [o for o in out if isinstance(o, SendCommand)]  # it never had the vehicle: nothing to hand back
    _late_plan_is_not_flown(r)


def test_a_lost_link_while_planning_cancels_the_request() -> None:
    r = _planning()
    r.run(r.core.cfg.heartbeat_timeout_s + 1.0, heartbeats=False)
    assert r.core.state is ControlState.IDLE
    _late_plan_is_not_flown(r)


def test_landing_while_planning_cancels_the_request() -> None:
    r = _planning()
    r.feed(ExtendedSysState(1, 1))  # MAV_LANDED_STATE_ON_GROUND
    r.run(0.2)
    assert r.core.state is ControlState.IDLE
    _late_plan_is_not_flown(r)


def test_a_new_request_while_starting_replaces_the_old_one() -> None:
    r = _starting()
    first = [o.plan_id for o in r.out if isinstance(o, StartPlanning)]
    r.orbit(radius=600.0)
    assert r.core.state is ControlState.PLANNING
    again = [o.plan_id for o in r.out if isinstance(o, StartPlanning)]
    assert len(again) == len(first) + 1 and again[-1] != first[-1]
    assert r.core.request is not None and r.core.request.radius_m == 600.0


def test_a_stop_while_starting_stops_streaming_and_asks_for_the_hold() -> None:
    r = _starting()
    out = _stop(r)
    assert r.core.state is ControlState.IDLE
    hold = [o for o in out if isinstance(o, SendCommand) and o.command == 176]
    assert hold and hold[0].params[1:3] == (4.0, 3.0)  # PX4 AUTO.LOITER
    assert setpoints(r.run(1.0)) == []


def test_a_lost_link_while_starting_stops_streaming() -> None:
    r = _starting()
    r.run(r.core.cfg.position_timeout_s + 0.5, positions=False)
    assert r.core.state is ControlState.IDLE
    assert setpoints(r.run(1.0)) == []


def test_landing_while_starting_stops_streaming() -> None:
    r = _starting()
    r.feed(ExtendedSysState(1, 1))
    r.run(0.2)
    assert r.core.state is ControlState.IDLE
    assert setpoints(r.run(1.0)) == []


def test_an_unsafe_replan_in_control_hands_the_vehicle_back() -> None:
    r = Rig()
    r.take_control()
    r.run(1.0)

    def nan_plan(scenario):  # type: ignore[no-untyped-def]
        p = plan_dubins(scenario)
        assert p.samples is not None
        p.samples.north_m[3:] = math.nan
        return p

    r.orbit(radius=600.0)  # a replan while in control ...
    r.run(0.2)
    r.solve(nan_plan)  # ... whose setpoints fail their check once it takes effect
    out = r.run(10.0)
    assert r.core.state is ControlState.IDLE
    assert any(isinstance(o, SendCommand) and o.command == 176 and o.params[1:3] == (4.0, 3.0) for o in out)
    assert all(all(math.isfinite(x) for x in s.position_ned_m) for s in setpoints(out))
