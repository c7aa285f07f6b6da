"""Closed loop in the simulator's PX4 fixed-wing model (sitl_bridge._fw_px4: path mode, NPFG, roll lag, TECS at
FW_AIRSPD_TRIM), companion core and autopilot in lockstep over MAVLink bytes (deterministic, no wall clock).

Issue 12, "What it must show" 1: the old time-indexed stream drifts when the aircraft's real speed differs from
the plan's (PX4 ignores the streamed speed and where the setpoint is along the path), and the path-indexed
executor holds the transfer to max 10 m / mean 3 m and the circle to 5 m with the plane flying 1-3 m/s slower
or faster than planned. The yardsticks are the issue's, not this code's: real PX4 SIH drifted to a mean 112 m
outside the circle with the plan 5 m/s faster than trim.
"""

from __future__ import annotations

import pytest

from companion.service._executors import TimeExecutor
from companion.service._executors._lockstep import fly

pytestmark = pytest.mark.slow

PLANNED_MPS = 20.0


@pytest.mark.parametrize("flown_mps", [17.0, 19.0, 21.0, 23.0])
def test_path_executor_holds_the_plan_whatever_speed_the_plane_flies(flown_mps: float) -> None:
    r = fly(flavor="px4", trim_mps=flown_mps, planned_mps=PLANNED_MPS)
    assert r.executor == "px4-fw-project"
    assert r.planned_speed_mps == PLANNED_MPS  # the plan says what it assumed
    assert r.transfer_max_m <= 10.0 and r.transfer_mean_m <= 3.0, r
    assert r.circle_max_m <= 5.0, r
    assert r.flown_length_m == pytest.approx(r.planned_length_m, rel=0.03)
    assert r.arrived  # "arrived on the circle" logged when it is on it


def test_time_indexed_stream_drifts_when_the_plan_is_faster_than_trim() -> None:
    # planned at 23 m/s (the configured cruise), flown at trim 20 m/s: the setpoint runs ahead along the path
    r = fly(flavor="px4", trim_mps=20.0, planned_mps=23.0, executor=TimeExecutor())
    # the setpoint runs ahead of the plane, PX4 takes the tangent of a point further round, and the plane ends
    # off the circle (real PX4 SIH: 112 m mean, all outside); the path-indexed executor: 0.2 m mean
    assert r.circle_max_m > 20.0 and r.circle_mean_m > 10.0, r
    # and the same plan flown by the aircraft's position stays on it
    ok = fly(flavor="px4", trim_mps=20.0, planned_mps=23.0)
    assert ok.circle_max_m <= 5.0, ok
