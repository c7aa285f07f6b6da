"""The link's one-way delay from TIMESYNC round trips, and the setpoints led by it (issue 13).

MAVLink TIMESYNC: we send ``tc1 = 0, ts1 = our time (ns)``; the autopilot answers ``tc1 = its time, ts1 = ours``;
the answer's arrival time minus ``ts1`` is the round trip, and half of it the one-way delay of a symmetric link.
"""

from __future__ import annotations

import pytest

from companion.service._config import ServiceConfig
from companion.service._core import CompanionCore
from companion.service._events import TimesyncIn


def _core() -> CompanionCore:
    return CompanionCore(ServiceConfig(system_id=1))


def test_no_round_trip_measured_means_no_lead() -> None:
    core = _core()
    assert core.link_delay_s == 0.0
    assert core._exec_input(10.0).now_s == 10.0


def test_the_lead_is_half_the_median_round_trip() -> None:
    core = _core()
    rtts = [0.62, 0.60, 0.75, 0.58, 0.59]  # one answer held up (a burst of jitter): the median ignores it
    t = 100.0
    for rtt in rtts:
        core.handle(TimesyncIn(system_id=1, tc1=int((t + 5.0) * 1e9), ts1=int(t * 1e9)), t + rtt)
        t += 1.0
    assert core.link_delay_s == pytest.approx(0.5 * 0.60)
    assert core._exec_input(200.0).now_s == pytest.approx(200.0 + 0.30)
    core.handle(TimesyncIn(system_id=1, tc1=int(300e9), ts1=int(200e9)), 203.0)  # 3 s: not an answer of ours
    assert core.link_delay_s == pytest.approx(0.30)


def test_timesync_from_another_system_is_not_a_measurement() -> None:
    core = _core()
    core.handle(TimesyncIn(system_id=7, tc1=int(5e9), ts1=int(1e9)), 1.4)
    assert core.link_delay_s == 0.0
