"""The control state machine's safety rules, checked on the table itself (:data:`TRANSITIONS`).

These are the rules docs/service.md promises, not a copy of the table: what each transition *does* to the
vehicle is tested through the core in tests/test_service_core.py and tests/test_service_control.py, and
``tools/mutate_control.py`` checks that every entry of the table is pinned down by some test.
"""

from __future__ import annotations

import itertools

import pytest

from companion.service import TRANSITIONS, ControlEvent, ControlState, TransitionError, next_state

S, E = ControlState, ControlEvent
LOSS_OF_CONTROL = (E.MODE_LOST, E.LINK_LOST, E.STOP, E.UNSAFE, E.NOT_FLYING, E.DIVERGED, E.MODE_TIMEOUT, E.PLAN_FAILED)


def test_only_a_request_leaves_idle() -> None:
    assert {e for (s, e) in TRANSITIONS if s is S.IDLE} == {E.REQUEST}


def test_every_way_out_of_control_ends_in_idle() -> None:
    for (s, e), after in TRANSITIONS.items():
        if e in LOSS_OF_CONTROL and not (s is S.ACTIVE and e is E.PLAN_FAILED):
            assert after is S.IDLE, (s, e)


def test_a_failed_replan_keeps_holding_what_we_fly() -> None:
    # "a failure to plan keeps the vehicle in its current safe state": in control, that is our circle
    assert next_state(S.ACTIVE, E.PLAN_FAILED) is S.ACTIVE


def test_control_is_entered_only_through_the_autopilots_confirmation() -> None:
    into_active = {(s, e) for (s, e), after in TRANSITIONS.items() if after is S.ACTIVE and s is not S.ACTIVE}
    assert into_active == {(S.STARTING, E.MODE_CONFIRMED)}


def test_streaming_starts_only_with_a_plan() -> None:
    into_starting = {(s, e) for (s, e), after in TRANSITIONS.items() if after is S.STARTING}
    assert into_starting == {(S.PLANNING, E.PLAN_READY)}


def test_divergence_only_while_in_control() -> None:
    # before the autopilot shows our mode it flies itself: its distance to our path is no divergence
    assert {s for (s, e) in TRANSITIONS if e is E.DIVERGED} == {S.ACTIVE}


def test_the_mode_can_be_lost_only_once_it_was_asked_for() -> None:
    assert {s for (s, e) in TRANSITIONS if e is E.MODE_LOST} == {S.STARTING, S.ACTIVE}


@pytest.mark.parametrize(
    "pair", [p for p in itertools.product(S, E) if p not in TRANSITIONS], ids=lambda p: f"{p[0].name}-{p[1].name}"
)
def test_events_outside_the_table_raise(pair: tuple[ControlState, ControlEvent]) -> None:
    with pytest.raises(TransitionError) as err:
        next_state(*pair)
    assert err.value.state is pair[0] and err.value.event is pair[1]
