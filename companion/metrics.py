"""Flight summary numbers, computed from arrays (pure: no I/O, no clock).

The demo calls :func:`flight_summary` on what the service saw; the report calls the same function on arrays
read back from the recording, so that both print the same numbers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["flight_summary", "path_length_m", "percentiles_ms", "tracking_errors"]

#: Window of reference (setpoint) time searched for the vehicle's nearest path point, s: a vehicle sits on
#: the path where the setpoint was earlier (real multicopters lag timed setpoints by about 1 s, a bad case by
#: several), and a window keeps the far side of a circle from being "the path".
TRACK_WINDOW_BEHIND_S = 30.0
TRACK_WINDOW_AHEAD_S = 5.0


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
    return {
        "p50": float(np.percentile(x, 50)),
        "p99": float(np.percentile(x, 99)),
        "max": float(np.max(x)),
        "n": int(x.size),
    }


def tracking_errors(
    track_t_s: ArrayLike,
    track_north_m: ArrayLike,
    track_east_m: ArrayLike,
    ref_t_s: ArrayLike,
    ref_north_m: ArrayLike,
    ref_east_m: ArrayLike,
    *,
    behind_s: float = TRACK_WINDOW_BEHIND_S,
    ahead_s: float = TRACK_WINDOW_AHEAD_S,
) -> dict[str, np.ndarray]:
    """Cross-track error and along-track lag of a flown track against a timed reference path.

    The reference is the timed setpoint path (times s, local NED north/east m, sorted by time). For every track
    sample at time ``t`` the nearest point of the reference polyline among the points timed in
    ``[t - behind_s, t + ahead_s]`` is found; its distance is the **cross-track error** (m), the reference time
    ``tau`` at that point gives the **along-track lag** ``t - tau`` (s, > 0 behind the timed setpoint), and
    the reference's arc length between ``tau`` and ``t`` the lag in metres. Samples outside the reference's
    time span are NaN.

    Returns
    -------
    dict of arrays, one entry per track sample: ``cross_track_m``, ``lag_s``, ``lag_m``, ``tau_s``.
    """
    t = np.asarray(track_t_s, float)
    qn, qe = np.asarray(track_north_m, float), np.asarray(track_east_m, float)
    rt = np.asarray(ref_t_s, float)
    rp = np.column_stack([np.asarray(ref_north_m, float), np.asarray(ref_east_m, float)])
    nan = np.full(t.shape, np.nan)
    out = {"cross_track_m": nan.copy(), "lag_s": nan.copy(), "lag_m": nan.copy(), "tau_s": nan.copy()}
    if rt.size < 2 or t.size == 0:
        return out
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(rp, axis=0).T))])
    lo = np.searchsorted(rt, t - behind_s, side="left")
    hi = np.searchsorted(rt, t + ahead_s, side="right")
    for i in np.flatnonzero((t >= rt[0]) & (t <= rt[-1])):
        a_i, b_i = max(lo[i] - 1, 0), min(hi[i] + 1, rt.size)
        if b_i - a_i < 2:
            continue
        a, b = rp[a_i : b_i - 1], rp[a_i + 1 : b_i]
        ab = b - a
        q = np.array([qn[i], qe[i]])
        den = np.einsum("ij,ij->i", ab, ab)
        u = np.clip(np.einsum("ij,ij->i", q - a, ab) / np.where(den > 0, den, 1.0), 0.0, 1.0)
        d = a + u[:, None] * ab - q
        dist2 = np.einsum("ij,ij->i", d, d)
        k = int(np.argmin(dist2))
        j = a_i + k
        tau = rt[j] + u[k] * (rt[j + 1] - rt[j])
        s_tau = arc[j] + u[k] * (arc[j + 1] - arc[j])
        out["cross_track_m"][i] = math.sqrt(dist2[k])
        out["tau_s"][i] = tau
        out["lag_s"][i] = t[i] - tau
        out["lag_m"][i] = float(np.interp(t[i], rt, arc)) - s_tau
    return out


def _stats(x: np.ndarray) -> dict[str, float | int | None]:
    """``{mean, p95, max, n}`` of the finite entries (None when there are none)."""
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"mean": None, "p95": None, "max": None, "n": 0}
    return {"mean": float(np.mean(x)), "p95": float(np.percentile(x, 95)), "max": float(np.max(x)), "n": int(x.size)}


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
    ref_t_s: ArrayLike | None = None,
    ref_north_m: ArrayLike | None = None,
    ref_east_m: ArrayLike | None = None,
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
    ref_t_s, ref_north_m, ref_east_m
        The timed reference path (the setpoints sent, sorted by time). With it the summary judges tracking the
        way vehicles fly (:func:`tracking_errors`), over the transfer ``[t_plan_start_s, t_arrival_s]``.

    Returns
    -------
    dict with ``planned_length_m``, ``flown_length_m``, ``length_error_pct`` (flown vs planned),
    ``arrival_radius_error_m`` (mean |distance to centre - radius| over the last quarter of the first lap after
    arrival), ``radius_error_max_m`` (the largest over that lap), ``lap_s`` (2 pi r / mean speed on the circle),
    ``lap_completed`` (the track covers a whole lap), ``solve_time_ms`` and ``setpoint_interval_ms``
    (``{p50, p99, max, n}``). With a reference path also ``cross_track_m`` and ``along_track_lag_s``
    (``{mean, p95, max, n}`` over the transfer), ``along_track_lag_m`` (the same in metres) and
    ``timed_error_m`` (distance to the *timed* setpoint: what a lagging vehicle inflates), and
    ``flown_length_path_m`` / ``length_error_path_pct``: the length flown from the moment the vehicle passes
    the plan's start point to the moment it reaches the plan's end (lag-compensated: a vehicle 1 s behind its
    setpoints flies the whole plan, just later). Numbers that cannot be computed are None.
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
            lap = ta <= t_end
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
    tracking: dict[str, object] = {}
    if ref_t_s is not None and ref_north_m is not None and ref_east_m is not None:
        tracking = _tracking_summary(
            t,
            n,
            e,
            np.asarray(ref_t_s, float),
            np.asarray(ref_north_m, float),
            np.asarray(ref_east_m, float),
            t_plan_start_s,
            t_arrival_s,
            planned_length_m,
        )
    return {
        **tracking,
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


def _tracking_summary(
    t: np.ndarray,
    n: np.ndarray,
    e: np.ndarray,
    rt: np.ndarray,
    rn: np.ndarray,
    re: np.ndarray,
    t0: float,
    t1: float,
    planned_length_m: float | None,
) -> dict[str, object]:
    order = np.argsort(rt, kind="stable")
    rt, rn, re = rt[order], rn[order], re[order]
    # the transfer plus the lag window after it: the vehicle reaches the plan's end later than its clock
    sel = (t >= t0) & (t <= t1 + TRACK_WINDOW_BEHIND_S)
    tr = tracking_errors(t[sel], n[sel], e[sel], rt, rn, re)
    ts, tau = t[sel], tr["tau_s"]
    during = np.isfinite(tau) & (tau >= t0) & (tau <= t1)  # samples whose nearest path point is in the plan
    timed = np.hypot(n[sel] - np.interp(ts, rt, rn), e[sel] - np.interp(ts, rt, re))
    out: dict[str, object] = {
        "cross_track_m": _stats(tr["cross_track_m"][during]),
        "along_track_lag_s": _stats(tr["lag_s"][during]),
        "along_track_lag_m": _stats(tr["lag_m"][during]),
        "timed_error_m": _stats(timed[(ts >= t0) & (ts <= t1)]),
        "flown_length_path_m": None,
        "length_error_path_pct": None,
    }
    fin = np.isfinite(tau)
    if np.count_nonzero(fin) >= 2:
        tau_mono = np.maximum.accumulate(tau[fin])
        t_fin = ts[fin]
        if tau_mono[0] <= t0 + 0.5 and tau_mono[-1] >= t1 - 0.5:  # the vehicle passed both ends of the plan
            ta = float(np.interp(t0, tau_mono, t_fin))
            tb = float(np.interp(t1, tau_mono, t_fin, right=t_fin[-1]))
            if tb > ta:
                wn, we = _window(t, n, e, ta, tb)
                flown = path_length_m(wn, we)
                out["flown_length_path_m"] = flown
                if planned_length_m:
                    out["length_error_path_pct"] = 100.0 * (flown - planned_length_m) / planned_length_m
    return out
