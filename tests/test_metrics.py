"""flight_summary against known answers: a track that flies a straight transfer and then circles exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.metrics import flight_summary, path_length_m, percentiles_ms


def _track(offset_m: float = 0.0, dt: float = 0.1) -> dict:  # type: ignore[type-arg]
    # 0..50 s: straight east at 20 m/s from (500, -1000) to (500, 0); then a cw circle of radius 500 about (0, 0)
    # (starting north of the centre, heading east), flown at radius 500 + offset for 200 s
    t1 = np.arange(0.0, 50.0, dt)
    n1 = np.full_like(t1, 500.0)
    e1 = -1000.0 + 20.0 * t1
    t2 = np.arange(50.0, 250.0 + dt / 2, dt)
    phi = 20.0 / 500.0 * (t2 - 50.0)
    r = 500.0 + offset_m
    return {
        "t": np.concatenate([t1, t2]),
        "n": np.concatenate([n1, r * np.cos(phi)]),
        "e": np.concatenate([e1, r * np.sin(phi)]),
    }


def test_known_lengths_and_radius_errors() -> None:
    tr = _track(offset_m=3.0)
    s = flight_summary(
        track_t_s=tr["t"],
        track_north_m=tr["n"],
        track_east_m=tr["e"],
        t_plan_start_s=0.0,
        t_arrival_s=50.0,
        circle_centre_ne_m=(0.0, 0.0),
        circle_radius_m=500.0,
        planned_length_m=1000.0,
        setpoint_t_s=np.arange(0, 10, 0.05),
        solve_time_ms=12.0,
    )
    assert s["flown_length_m"] == pytest.approx(1000.0 + math.hypot(3.0, 2.0) - 2.0, abs=1e-6)  # the 3 m step out
    # the first sample after arrival jumps 3 m out: the error is 3 m over the whole lap
    assert s["arrival_radius_error_m"] == pytest.approx(3.0, abs=1e-6)
    assert s["radius_error_max_m"] == pytest.approx(3.0, abs=1e-6)
    assert s["lap_s"] == pytest.approx(2 * math.pi * 500.0 / 20.0, rel=0.01)
    assert s["lap_completed"] is True
    assert s["setpoint_interval_ms"]["p50"] == pytest.approx(50.0)
    assert s["solve_time_ms"] == 12.0


def test_exact_track_has_no_errors() -> None:
    tr = _track()
    s = flight_summary(
        track_t_s=tr["t"],
        track_north_m=tr["n"],
        track_east_m=tr["e"],
        t_plan_start_s=0.0,
        t_arrival_s=50.0,
        circle_centre_ne_m=(0.0, 0.0),
        circle_radius_m=500.0,
        planned_length_m=1000.0,
    )
    assert s["flown_length_m"] == pytest.approx(1000.0, abs=1e-6)
    assert s["length_error_pct"] == pytest.approx(0.0, abs=1e-6)
    assert s["arrival_radius_error_m"] == pytest.approx(0.0, abs=0.01)  # chords sit inside the circle by < 1 cm


def test_incomplete_data_gives_none_not_a_guess() -> None:
    tr = _track()
    s = flight_summary(
        track_t_s=tr["t"][:100],
        track_north_m=tr["n"][:100],
        track_east_m=tr["e"][:100],
        t_plan_start_s=0.0,
        t_arrival_s=50.0,
        circle_centre_ne_m=(0.0, 0.0),
        circle_radius_m=500.0,
    )
    assert s["flown_length_m"] is None and s["arrival_radius_error_m"] is None and s["planned_length_m"] is None
    assert s["lap_completed"] is False
    assert s["setpoint_interval_ms"] == {"p50": None, "p99": None, "max": None, "n": 0}


def test_intervals_only_within_a_session() -> None:
    t = [0.0, 0.05, 0.10, 5.0, 5.05]
    s = flight_summary(
        track_t_s=[0, 1],
        track_north_m=[0, 0],
        track_east_m=[0, 1],
        t_plan_start_s=0,
        t_arrival_s=1,
        circle_centre_ne_m=(0, 0),
        circle_radius_m=1.0,
        setpoint_t_s=t,
        setpoint_session=[1, 1, 1, 2, 2],
    )
    assert s["setpoint_interval_ms"]["max"] == pytest.approx(50.0)
    assert s["setpoint_interval_ms"]["n"] == 3


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(0.0, 1000.0), min_size=1, max_size=50))
def test_percentiles_are_ordered(x: list[float]) -> None:
    p = percentiles_ms(x)
    assert p["p50"] <= p["p99"] <= p["max"] == max(x)  # type: ignore[operator]


def test_path_length_of_a_square() -> None:
    assert path_length_m([0, 0, 1, 1, 0], [0, 1, 1, 0, 0]) == pytest.approx(4.0)


# ------------------------------------------------------------------------------------- tracking (issue 10 row 5)


def _lagged(tr: dict, lag_s: float) -> dict:  # type: ignore[type-arg]
    """The same track flown ``lag_s`` later (the vehicle where the reference was ``lag_s`` ago)."""
    t = tr["t"]
    return {"t": t, "n": np.interp(t - lag_s, t, tr["n"]), "e": np.interp(t - lag_s, t, tr["e"])}


def _summary(track: dict, ref: dict) -> dict:  # type: ignore[type-arg]
    return flight_summary(
        track_t_s=track["t"],
        track_north_m=track["n"],
        track_east_m=track["e"],
        t_plan_start_s=0.0,
        t_arrival_s=50.0,
        circle_centre_ne_m=(0.0, 0.0),
        circle_radius_m=500.0,
        planned_length_m=1000.0,
        ref_t_s=ref["t"],
        ref_north_m=ref["n"],
        ref_east_m=ref["e"],
    )


def test_a_vehicle_one_second_behind_is_on_the_path_and_passes() -> None:
    from companion.service.demo import check

    ref = _track(dt=0.05)
    s = _summary(_lagged(ref, 1.0), ref)
    # hand computation: 1 s at 20 m/s is 20 m behind the timed setpoint, and 0 m off the path
    assert s["along_track_lag_s"]["mean"] == pytest.approx(1.0, abs=0.02)
    assert s["along_track_lag_m"]["mean"] == pytest.approx(20.0, abs=0.5)
    assert s["cross_track_m"]["max"] < 0.5
    assert s["timed_error_m"]["mean"] == pytest.approx(20.0, abs=1.0)
    # the time-window length misses the last 20 m (what real PX4 showed as -11 to -15 %); along the path not
    assert s["length_error_pct"] == pytest.approx(-2.0, abs=0.2)
    assert s["length_error_path_pct"] == pytest.approx(0.0, abs=0.2)
    assert check(s) is None


def test_a_vehicle_off_the_path_fails() -> None:
    from companion.service.demo import check

    ref = _track(dt=0.05)
    off = dict(ref)
    off["n"] = np.where(ref["t"] < 50.0, ref["n"] + 20.0, ref["n"])  # 20 m north of the straight transfer
    s = _summary(off, ref)
    assert s["cross_track_m"]["p95"] == pytest.approx(20.0, abs=0.5)
    assert s["along_track_lag_s"]["mean"] == pytest.approx(0.0, abs=0.05)
    reason = check(s)
    assert reason is not None and "cross-track" in reason


def test_cross_track_is_the_distance_to_the_path_not_to_a_sample() -> None:
    from companion.metrics import tracking_errors

    # reference: east along north = 0 at 10 m/s, sampled every 1 s; a vehicle 3 m north, halfway between samples
    rt = np.arange(0.0, 11.0)
    out = tracking_errors([5.5], [3.0], [50.0], rt, np.zeros_like(rt), 10.0 * rt)
    assert out["cross_track_m"][0] == pytest.approx(3.0)
    assert out["lag_s"][0] == pytest.approx(0.5)  # it is where the setpoint was at 5.0 s
    assert out["lag_m"][0] == pytest.approx(5.0)
