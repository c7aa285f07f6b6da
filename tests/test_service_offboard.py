"""The control state machine: every transition in the table, and every pair not in it raises."""

from __future__ import annotations

import itertools

import pytest

from companion.service import TRANSITIONS, ControlEvent, ControlState, TransitionError, next_state

S, E = ControlState, ControlEvent

EXPECTED = {
    (S.IDLE, E.REQUEST): S.PLANNING,
    (S.PLANNING, E.REQUEST): S.PLANNING,
    (S.PLANNING, E.PLAN_READY): S.STARTING,
    (S.PLANNING, E.PLAN_FAILED): S.IDLE,
    (S.PLANNING, E.STOP): S.IDLE,
    (S.PLANNING, E.LINK_LOST): S.IDLE,
    (S.PLANNING, E.NOT_FLYING): S.IDLE,
    (S.STARTING, E.REQUEST): S.PLANNING,
    (S.STARTING, E.MODE_CONFIRMED): S.ACTIVE,
    (S.STARTING, E.MODE_TIMEOUT): S.IDLE,
    (S.STARTING, E.MODE_LOST): S.IDLE,
    (S.STARTING, E.STOP): S.IDLE,
    (S.STARTING, E.LINK_LOST): S.IDLE,
    (S.STARTING, E.NOT_FLYING): S.IDLE,
    (S.STARTING, E.UNSAFE): S.IDLE,
    (S.ACTIVE, E.REQUEST): S.ACTIVE,
    (S.ACTIVE, E.PLAN_READY): S.ACTIVE,
    (S.ACTIVE, E.PLAN_FAILED): S.ACTIVE,
    (S.ACTIVE, E.MODE_LOST): S.IDLE,
    (S.ACTIVE, E.STOP): S.IDLE,
    (S.ACTIVE, E.LINK_LOST): S.IDLE,
    (S.ACTIVE, E.NOT_FLYING): S.IDLE,
    (S.ACTIVE, E.UNSAFE): S.IDLE,
    (S.ACTIVE, E.DIVERGED): S.IDLE,
}


def test_table_is_exactly_the_documented_one() -> None:
    assert TRANSITIONS == EXPECTED


@pytest.mark.parametrize(("pair", "after"), sorted(EXPECTED.items(), key=lambda kv: (kv[0][0].value, kv[0][1].value)),
                         ids=lambda x: "-".join(v.name for v in x) if isinstance(x, tuple) else x.name)
def test_each_transition(pair: tuple[ControlState, ControlEvent], after: ControlState) -> None:
    assert next_state(*pair) is after


ILLEGAL = [p for p in itertools.product(S, E) if p not in EXPECTED]


@pytest.mark.parametrize("pair", ILLEGAL, ids=lambda p: f"{p[0].name}-{p[1].name}")
def test_illegal_events_raise(pair: tuple[ControlState, ControlEvent]) -> None:
    with pytest.raises(TransitionError) as err:
        next_state(*pair)
    assert err.value.state is pair[0] and err.value.event is pair[1]


def test_only_a_request_leaves_idle_and_mode_lost_only_from_active() -> None:
    assert [e for (s, e) in EXPECTED if s is S.IDLE] == [E.REQUEST]
    assert [s for (s, e) in EXPECTED if e is E.MODE_LOST] == [S.STARTING, S.ACTIVE]
    # every way out of control ends in IDLE, never back in control
    for (_s, e), after in EXPECTED.items():
        if e in (E.MODE_LOST, E.LINK_LOST, E.STOP, E.UNSAFE, E.NOT_FLYING, E.DIVERGED):
            assert after is S.IDLE


def test_divergence_only_while_in_control() -> None:
    # before the autopilot shows our mode it flies itself: its distance to our path is no divergence
    assert [s for (s, e) in EXPECTED if e is E.DIVERGED] == [S.ACTIVE]
    assert next_state(S.ACTIVE, E.DIVERGED) is S.IDLE
