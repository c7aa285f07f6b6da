"""Closed loop in the simulator's PX4 fixed-wing model (sitl_bridge._fw_px4: path mode, NPFG, roll lag, TECS at
FW_AIRSPD_TRIM), companion core and autopilot in lockstep over MAVLink bytes (deterministic, no wall clock).

Issue 12, "What it must show" 1: the old time-indexed stream drifts when the aircraft's real speed differs from
the plan's (PX4 ignores the streamed speed and where the setpoint is along the path), and the path-indexed
executor holds the transfer to max 10 m / mean 3 m and the circle to 5 m with the plane flying 1-3 m/s slower
or faster than planned. The yardsticks are the issue's, not this code's: real PX4 SIH drifted to a mean 112 m
outside the circle with the plan 5 m/s faster than trim.

The airframe (``TEST_AIRFRAME``): 150 m minimum radius, +-4 m/s^2 lateral. The plan's turns are at that radius,
so the aircraft flies them at its bank limit, with nothing left to win back heading lost at a turn's entry: the
plan planned at 23 m/s starts with a bank reversal (-15 deg on the loiter to +17 deg on its first arc), and
before the executor took a plan up FW_R_TC early that cost ``V tau dkappa`` = 22 x 0.4 x (1/196 + 1/150) = 0.10
rad of heading, 9.1 m / 4.2 m on the transfer.
"""

from __future__ import annotations

import dataclasses

import pytest

from companion.service._executors import TimeExecutor
from companion.service._executors._lockstep import TEST_AIRFRAME, FlightResult, fly

pytestmark = pytest.mark.slow

#: (planned, flown) m/s: 1 and 3 m/s slower and faster than planned, at 20 m/s and at 23 m/s (the case missed
#: before, 9.1 / 4.2 m); 23 -> 26 is outside the plan's acceleration box, see the last test
CASES = [(20.0, 17.0), (20.0, 19.0), (20.0, 21.0), (20.0, 23.0), (23.0, 20.0), (23.0, 22.0), (23.0, 24.0)]


def _holds_the_bar(r: FlightResult) -> None:
    assert r.transfer_max_m <= 10.0 and r.transfer_mean_m <= 3.0, r
    assert r.circle_max_m <= 5.0, r


@pytest.mark.parametrize(("planned_mps", "flown_mps"), CASES)
def test_path_executor_holds_the_plan_whatever_speed_the_plane_flies(planned_mps: float, flown_mps: float) -> None:
    r = fly(flavor="px4", trim_mps=flown_mps, planned_mps=planned_mps)
    assert r.executor == "px4-fw-project"
    assert r.planned_speed_mps == planned_mps  # the plan says what it assumed
    _holds_the_bar(r)
    assert r.flown_length_m == pytest.approx(r.planned_length_m, rel=0.03)
    assert r.arrived  # "arrived on the circle" logged when it is on it


def test_the_bar_holds_with_px4s_own_npfg_period_too() -> None:
    # the model lengthens NPFG_PERIOD for an airframe that cannot bank FW_R_LIM (27.9 s here); PX4's default is
    # 10 s (fw_mode_manager_params.yaml) and the SIH airplane does not change it: the executor must not need
    # the longer one (nor a shorter one) to hold the bar in the case missed before
    r = fly(flavor="px4", trim_mps=20.0, planned_mps=23.0, params={"NPFG_PERIOD": 10.0})
    _holds_the_bar(r)


def test_three_faster_than_a_23_plan_is_beyond_the_airframe_not_the_executor() -> None:
    # 26 m/s on the plan's 150 m turns needs 26^2 / 150 = 4.51 m/s^2, the airframe has 4 (a 169 m radius at best):
    # no path follower keeps it on them. An airframe with lateral acceleration to spare holds the bar.
    agile = dataclasses.replace(TEST_AIRFRAME, accel_body_y_mps2=(-5.0, 5.0), r_min_m=120.0)
    r = fly(flavor="px4", trim_mps=26.0, planned_mps=23.0, airframe=agile)
    _holds_the_bar(r)


def test_time_indexed_stream_drifts_when_the_plan_is_faster_than_trim() -> None:
    # planned at 23 m/s (the configured cruise), flown at trim 20 m/s: the setpoint runs ahead along the path,
    # PX4 takes the tangent of a point further round, and the plane ends off the circle (real PX4 SIH: 112 m
    # mean, all outside); the same plan flown by the aircraft's position: CASES (23, 20), within 1 m
    r = fly(flavor="px4", trim_mps=20.0, planned_mps=23.0, executor=TimeExecutor())
    assert r.circle_max_m > 20.0 and r.circle_mean_m > 10.0, r
