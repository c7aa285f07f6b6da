"""Commands that survive loss (issue 11) and a resent request answered once (issue 10 row 9), on the pure core.

Expected behaviour: a mode command is repeated every 0.5 s (vehicle time) until the HEARTBEAT shows the mode,
and given up at ``mode_switch_timeout_s``; a request resent because its ACK was lost gets the same ACK and
starts nothing.
"""

from __future__ import annotations

from test_service_core import Rig, acks

from companion.service import ControlState
from companion.service._core import StartPlanning
from companion.service._events import CommandRequest, SendCommand


def _mode_cmds(out: list, main: float) -> list[SendCommand]:  # type: ignore[type-arg]
    return [o for o in out if isinstance(o, SendCommand) and o.command == 176 and o.params[1] == main]


def test_do_set_mode_lost_once_is_resent_until_the_heartbeat_shows_offboard() -> None:
    r = Rig()
    r.orbit()
    r.run(0.5)
    r.solve()
    out = r.run(1.3)  # warm-up 1.2 s, then OFFBOARD asked: that one is "lost"
    assert len(_mode_cmds(out, 6.0)) == 1
    out = r.run(1.0)  # no HEARTBEAT shows OFFBOARD: asked again every 0.5 s
    assert len(_mode_cmds(out, 6.0)) == 2
    r.heartbeat("OFFBOARD")
    assert r.core.state is ControlState.ACTIVE
    assert _mode_cmds(r.run(2.0), 6.0) == []  # confirmed: no more


def test_offboard_resends_stop_at_the_mode_switch_timeout() -> None:
    r = Rig(mode_switch_timeout_s=3.0)
    r.orbit()
    r.run(0.5)
    r.solve()
    out = r.run(1.2 + 3.2)
    assert 6 <= len(_mode_cmds(out, 6.0)) <= 8  # at 0, 0.5, ..., 3.0 s after the first
    assert r.core.state is ControlState.IDLE


def test_hold_on_stop_is_resent_until_the_heartbeat_leaves_offboard() -> None:
    r = Rig()
    r.take_control()
    out = r.feed(CommandRequest(255, 190, 1, 191, 193, (0, 0, 0, 0, 0, 0, 0)))
    assert len(_mode_cmds(out, 4.0)) == 1 and r.core.hold_pending
    out = r.run(1.6, heartbeats=False)  # lost: the vehicle still says OFFBOARD
    assert len(_mode_cmds(out, 4.0)) == 3
    r.heartbeat("AUTO.LOITER")
    out = r.run(2.0)
    assert _mode_cmds(out, 4.0) == [] and not r.core.hold_pending
    assert any("hold confirmed by HEARTBEAT" in getattr(o, "text", "") for o in out)


def test_a_resent_orbit_is_answered_the_same_and_started_once() -> None:
    r = Rig()
    first = r.orbit()
    jobs = [o for o in first if isinstance(o, StartPlanning)]
    assert [a.result for a in acks(first)] == [0] and len(jobs) == 1
    r.run(0.7)
    again = r.orbit()  # the ACK was lost: the same COMMAND_INT again
    assert [a.result for a in acks(again)] == [0]
    assert [o for o in again if isinstance(o, StartPlanning)] == []
    assert r.core.pending is not None and r.core.pending.plan_id == jobs[0].plan_id
    other = r.orbit(y=16_000_000)  # a different request is a new one
    assert [o for o in other if isinstance(o, StartPlanning)]
