"""Which landed states count as flying (issue 10 row 7: PX4 refused a plane in its take-off climb, 48 m up at
12.6 m/s, as "vehicle landed (not airborne)" because EXTENDED_SYS_STATE said TAKEOFF).

Expected values from MAVLink common.xml (MAV_LANDED_STATE: 1 ON_GROUND "MAV is landed (on ground)", 2 IN_AIR,
3 TAKEOFF "MAV currently taking off", 4 LANDING "MAV currently landing") and PX4's EXTENDED_SYS_STATE stream,
which sends 3 and 4 only when its land detector says not landed.
"""

from __future__ import annotations

import pytest
from test_service_core import Rig, acks

from companion.service import ControlState
from companion.service._events import LocalPosition


@pytest.mark.parametrize("landed", [2, 3, 4], ids=["in_air", "takeoff", "landing"])
def test_in_air_taking_off_and_landing_are_flying(landed: int) -> None:
    rig = Rig(landed=landed)  # 100 m up on its circle at 20 m/s
    rig.take_control()
    rig.run(3.0)
    assert rig.core.state is ControlState.ACTIVE


@pytest.mark.parametrize("landed", [3, 4])
def test_a_take_off_climb_is_accepted(landed: int) -> None:
    rig = Rig(landed=landed)
    (ack,) = acks(rig.orbit())
    assert ack.result == 0


def test_on_ground_is_refused() -> None:
    rig = Rig(landed=1)
    (ack,) = acks(rig.orbit())
    assert ack.result == 2 and "landed" in rig.core.last_refusal


@pytest.mark.parametrize(("landed", "what"), [(3, "taking off"), (4, "landing")])
def test_a_transition_near_the_ground_is_refused_for_now(landed: int, what: str) -> None:
    rig = Rig(landed=landed)
    rig.feed(LocalPosition(1, int(rig.t * 1000) + 1, (0.0, 0.0, -2.0), (0.0, 0.0, -1.0)))  # 2 m up, below 5 m
    (ack,) = acks(rig.orbit())
    assert ack.result == 1  # TEMPORARILY_REJECTED: it will be flying in a moment
    assert what in rig.core.last_refusal and "below 5 m" in rig.core.last_refusal
