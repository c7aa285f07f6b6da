"""Closed loop in the simulator's ArduPlane GUIDED model (sitl_bridge._fw_arduplane: GUIDED_CHANGE_HEADING's P
loop on the course with GUIDED_P and the accel-limit bank, RLL2SRV_TCONST roll lag, TECS at CHANGE_SPEED's or
AIRSPEED_CRUISE, L1 loiter round the guided point), companion core and autopilot in lockstep (deterministic).

Issue 12, "What it must show" 2: the heading strategy's cross-track mean stays under 7 m on the transfer's arcs
and on the circle (real ArduPlane SITL with heading commands: 6.7 m on a 300 m arc, 8.4 m on a 250 m circle), also
when the plane does not fly the speed planned; here the PX4 bar is asked of it too (transfer max 10 m / mean 3 m,
circle 5 m, 1-3 m/s slower or faster than planned). When the companion dies mid-transfer the aircraft loiters at
the safe point (the target circle's centre and radius that the executor's DO_REPOSITION set), once the
companion-side watchdog has cleared the heading mode; without it, it flies its last course away for ever.

23 -> 26 m/s is not asked: the plan's 150 m turns need 26^2 / 150 = 4.51 m/s^2 at 26 m/s, above the 4 m/s^2 the
executor allows CHANGE_HEADING (its acceleration limit is the planner's box).
"""

from __future__ import annotations

import pytest

from companion.service._executors._lockstep import fly

pytestmark = pytest.mark.slow


@pytest.mark.parametrize(
    ("planned_mps", "flown_mps"), [(20.0, 17.0), (20.0, 19.0), (20.0, 21.0), (20.0, 23.0), (23.0, 20.0)]
)
def test_heading_commands_hold_the_transfer_and_the_circle(planned_mps: float, flown_mps: float) -> None:
    r = fly(flavor="ardupilot", trim_mps=flown_mps, planned_mps=planned_mps)
    assert r.executor == "arduplane-heading"
    assert r.transfer_mean_m < 7.0 and r.circle_mean_m < 7.0, r  # the SITL: 6.7 and 8.4 m
    assert r.transfer_max_m <= 10.0 and r.transfer_mean_m <= 3.0, r
    assert r.circle_max_m <= 5.0, r
    assert r.flown_length_m == pytest.approx(r.planned_length_m, rel=0.03)
    assert r.arrived


def test_companion_dying_mid_transfer_leaves_the_plane_loitering_at_the_safe_point() -> None:
    # the target circle: centre (0, 700), r 200 m; the companion dies 10 s into the transfer
    r = fly(flavor="ardupilot", die_after_s=10.0, after_death_s=240.0)
    # round the safe point (the target circle's centre) at about its radius: ArduPlane's L1 loiter runs wider
    # than asked (radius x EAS2TAS^2 and the L1 capture; SITL: about 16 m wider), so the radius gets 10 %
    assert r.loiter_centre_error_m < 5.0, r
    assert r.loiter_radius_m == pytest.approx(200.0, rel=0.1), r
    assert r.max_distance_from_centre_m < 1000.0


def test_without_the_watchdog_the_last_heading_holds_for_ever() -> None:
    r = fly(flavor="ardupilot", die_after_s=10.0, deadman=False, after_death_s=240.0)
    assert r.max_distance_from_centre_m > 3000.0  # 240 s on its last course at 20 m/s
