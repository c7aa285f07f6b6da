"""The vehicle clock the recording stamps samples with (issue 10 row 12: around a LOITER takeover 367 of 5855
vehicle samples were stamped 6-116 s too early, wall times right).

The spread 116 s down to 6 s is what the old TIMESYNC filter (offset <- 0.8 offset + 0.2 measurement) does
after one measurement ~580 s wrong: 0.2 * 580 = 116 s, decaying by 0.8 per answer (1 Hz) to 6 s about 13 s
later. One such answer (a reply to another client's TIMESYNC, a component with its own clock) must not move
the vehicle clock; a real jump (the autopilot rebooted) must still be followed.
"""

from __future__ import annotations

import pytest
from test_service_core import Rig

from companion.service._events import TimesyncIn

OFFSET_S = 100.0  # the vehicle booted 100 s before the service


def _answer(rig: Rig, offset_s: float, rtt_s: float = 0.01) -> None:
    """A TIMESYNC answer to a request we sent rtt_s ago, from a clock offset_s ahead of ours."""
    ts1 = round((rig.t - rtt_s) * 1e9)
    tc1 = round((rig.t - rtt_s / 2 + offset_s) * 1e9)
    rig.feed(TimesyncIn(1, tc1, ts1))


def _synced() -> Rig:
    rig = Rig()
    for _ in range(5):
        rig.run(1.0)
        _answer(rig, OFFSET_S)
    assert rig.core.vehicle_time_s(rig.t) == pytest.approx(rig.t + OFFSET_S, abs=1e-3)
    return rig


def test_one_wrong_answer_does_not_move_the_vehicle_clock() -> None:
    rig = _synced()
    _answer(rig, OFFSET_S - 580.0)  # one answer from a clock 580 s behind
    assert rig.core.vehicle_time_s(rig.t) == pytest.approx(rig.t + OFFSET_S, abs=1e-3)  # old filter: 116 s early
    for _ in range(15):
        rig.run(1.0)
        _answer(rig, OFFSET_S)
        assert rig.core.vehicle_time_s(rig.t) == pytest.approx(rig.t + OFFSET_S, abs=1e-3)


def test_a_few_scattered_wrong_answers_are_all_ignored() -> None:
    rig = _synced()
    for bogus in (-580.0, 3.0, -40.0, 900.0, -580.0, 12.0):
        _answer(rig, bogus)
        rig.run(0.5)
        _answer(rig, OFFSET_S)
    assert rig.core.vehicle_time_s(rig.t) == pytest.approx(rig.t + OFFSET_S, abs=1e-3)


def test_a_real_clock_jump_is_followed() -> None:
    rig = _synced()
    for _ in range(5):  # the autopilot rebooted: its clock is now 2 s ahead of ours, every answer says so
        rig.run(1.0)
        _answer(rig, 2.0)
    assert rig.core.vehicle_time_s(rig.t) == pytest.approx(rig.t + 2.0, abs=1e-3)
    assert any("clock jumped" in o.text for o in rig.out if hasattr(o, "text") and hasattr(o, "kind"))
