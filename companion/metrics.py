"""Flight summary numbers, computed from arrays (pure: no I/O, no clock).

The demo calls :func:`flight_summary` on what the service saw; the report calls the same function on arrays
read back from the recording, so that both print the same numbers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["flight_summary", "path_length_m", "percentiles_ms"]


def path_length_m(north_m: ArrayLike, east_m: ArrayLike) -> float:
    """Polyline length of a horizontal path, m."""
    n = np.asarray(north_m, float)
    e = np.asarray(east_m, float)
    if n.size < 2:
        return 0.0
    return float(np.sum(np.hypot(np.diff(n), np.diff(e))))


def percentiles_ms(intervals_ms: ArrayLike) -> dict[str, float | int | None]:
    """``{p50, p99, max, n}`` of a set of intervals (ms); None entries when there are none."""
    x = np.asarray(intervals_ms, float)
    if x.size == 0:
        return {"p50": None, "p99": None, "max": None, "n": 0}
    return {"p50": float(np.percentile(x, 50)), "p99": float(np.percentile(x, 99)), "max": float(np.max(x)),
            "n": int(x.size)}


def _window(t: np.ndarray, n: np.ndarray, e: np.ndarray, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
    """Track positions on [t0, t1], with the end points linearly interpolated in."""
    inside = (t > t0) & (t < t1)
    ts = np.concatenate([[t0], t[inside], [t1]])
    return np.interp(ts, t, n), np.interp(ts, t, e)


def flight_summary(
    *,
    track_t_s: ArrayLike,
    track_north_m: ArrayLike,
    track_east_m: ArrayLike,
    t_plan_start_s: float,
    t_arrival_s: float,
    circle_centre_ne_m: tuple[float, float],
    circle_radius_m: float,
    planned_length_m: float | None = None,
    plan_north_m: ArrayLike | None = None,
    plan_east_m: ArrayLike | None = None,
    setpoint_t_s: ArrayLike = (),
    setpoint_session: Sequence[int] | None = None,
    solve_time_ms: float | None = None,
) -> dict[str, object]:
    """The demo's summary of one transfer.

    Parameters (times are the vehicle's clock, s; positions local NED, m)
    ----------
    track_t_s, track_north_m, track_east_m
        The vehicle's positions as reported (LOCAL_POSITION_NED), sorted by time.
    t_plan_start_s, t_arrival_s
        When the (last) plan took effect and when it ends on the circle.
    circle_centre_ne_m, circle_radius_m
        The target circle.
    planned_length_m
        The plan's own length; if None, the polyline length of ``plan_north_m``/``plan_east_m``.
    setpoint_t_s, setpoint_session
        When each setpoint was sent; intervals are taken only between setpoints of the same session
        (a session is one continuous stream; default: all one session).
    solve_time_ms
        The planner's solve time (passed through).

    Returns
    -------
    dict with ``planned_length_m``, ``flown_length_m``, ``length_error_pct`` (flown vs planned),
    ``arrival_radius_error_m`` (mean |distance to centre - radius| over the last quarter of the first lap after
    arrival), ``radius_error_max_m`` (the largest over that lap), ``lap_s`` (2 pi r / mean speed on the circle),
    ``lap_completed`` (the track covers a whole lap), ``solve_time_ms`` and ``setpoint_interval_ms``
    (``{p50, p99, max, n}``). Numbers that cannot be computed are None.
    """
    t = np.asarray(track_t_s, float)
    n = np.asarray(track_north_m, float)
    e = np.asarray(track_east_m, float)
    if planned_length_m is None and plan_north_m is not None and plan_east_m is not None:
        planned_length_m = path_length_m(plan_north_m, plan_east_m)
    flown = None
    if t.size >= 2 and t[0] <= t_plan_start_s and t[-1] >= t_arrival_s:
        wn, we = _window(t, n, e, t_plan_start_s, t_arrival_s)
        flown = path_length_m(wn, we)
    cn, ce = circle_centre_ne_m
    lap_s = err_mean = err_max = None
    lap_done = False
    after = t >= t_arrival_s
    if np.count_nonzero(after) >= 2:
        ta, na, ea = t[after], n[after], e[after]
        dt = np.diff(ta)
        span = float(ta[-1] - ta[0])
        # the lap's mean speed: distance over time (a mean of per-sample speeds over-weights bursty samples)
        mean_speed = path_length_m(na, ea) / span if span > 0 and dt.size else 0.0
        if mean_speed > 0.1:
            lap_s = 2.0 * math.pi * circle_radius_m / mean_speed
            lap_done = bool(ta[-1] >= t_arrival_s + lap_s)
            t_end = min(t_arrival_s + lap_s, float(ta[-1]))
            lap = (ta <= t_end)
            err = np.abs(np.hypot(na - cn, ea - ce) - circle_radius_m)
            err_max = float(np.max(err[lap])) if np.any(lap) else None
            last = lap & (ta >= t_arrival_s + 0.75 * (t_end - t_arrival_s))
            err_mean = float(np.mean(err[last])) if np.any(last) else None
    st = np.asarray(setpoint_t_s, float)
    if st.size >= 2:
        d = np.diff(st) * 1000.0
        if setpoint_session is not None:
            s = np.asarray(setpoint_session)
            d = d[s[1:] == s[:-1]]
        intervals = percentiles_ms(d)
    else:
        intervals = percentiles_ms([])

    def num(x: float | None) -> float | None:
        return None if x is None or not math.isfinite(x) else float(x)

    length_err = None
    if flown is not None and planned_length_m:
        length_err = 100.0 * (flown - planned_length_m) / planned_length_m
    return {
        "planned_length_m": num(planned_length_m),
        "flown_length_m": num(flown),
        "length_error_pct": num(length_err),
        "arrival_radius_error_m": num(err_mean),
        "radius_error_max_m": num(err_max),
        "lap_s": num(lap_s),
        "lap_completed": lap_done,
        "solve_time_ms": num(solve_time_ms),
        "setpoint_interval_ms": intervals,
    }
