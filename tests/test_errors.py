"""The error tree: one root, and errors survive pickling (planning runs in worker processes)."""

from __future__ import annotations

import pickle

import pytest

from companion import errors


@pytest.mark.parametrize(
    "exc",
    [
        errors.ConfigError("rates.setpoint_hz", "must be >= 2"),
        errors.ScenarioError("limits.v_min_mps", "must be > 0, got -1"),
        errors.CommandRejected(176, 4, "denied"),
        errors.InfeasibleError("no transfer"),
        errors.LinkTimeout("no heartbeat for 3 s"),
        errors.RemoteProtocolError("bad CRC"),
    ],
)
def test_errors_pickle_round_trip(exc: errors.CompanionError) -> None:
    back = pickle.loads(pickle.dumps(exc))
    assert type(back) is type(exc)
    assert str(back) == str(exc)
    assert isinstance(back, errors.CompanionError)


def test_config_errors_name_the_field() -> None:
    exc = errors.ScenarioError("circle.radius_m", "100 m is tighter than the turn radius 500 m")
    assert exc.field == "circle.radius_m"
    assert str(exc).startswith("circle.radius_m: ")
    assert isinstance(exc, ValueError)
