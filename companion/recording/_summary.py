"""The flight's summary numbers, computed from a recording alone (pure once the arrays are read).

``arrays_from_recording(rec)`` pulls the arrays a summary needs out of a :class:`Recording`;
``summary_from_recording(rec)`` turns them into the summary dict, calling the service's pure
``companion.metrics.flight_summary`` for the shared numbers so that the report and the demo agree by
construction; the numbers only the report has (time on circle, replans, failsafes, ...) are added here.

A recording can hold several requests (a plan logged with reason ``request`` starts one; the plans after it
with other reasons are its replans). Each request is summarised on its own (``requests``: its own plans, its
own circle, the track from its first plan until the next request's transfer takes effect); the top-level
shared numbers are the last request's, as the demo prints them.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from companion.recording._reader import Recording

__all__ = [
    "ON_CIRCLE_TOLERANCE_M",
    "REQUEST_REASON",
    "CircleRecord",
    "FlightArrays",
    "arrays_from_recording",
    "compare_summaries",
    "request_groups",
    "stored_summary",
    "summary_from_arrays",
    "summary_from_recording",
]

#: A vehicle within this distance of the target circle counts as on it (time on circle).
ON_CIRCLE_TOLERANCE_M = 10.0


@dataclass(frozen=True, slots=True, kw_only=True)
class PlanRecord:
    index: int
    t_vehicle_s: float
    t_start_vehicle_s: float
    reason: str
    status: str
    length_m: float
    duration_s: float
    gap: float
    solve_time_ms: float
    north_m: np.ndarray
    east_m: np.ndarray


@dataclass(frozen=True, slots=True, kw_only=True)
class CircleRecord:
    """A target circle as logged (``world/circles/target``), from vehicle time ``t_vehicle_s`` on."""

    t_vehicle_s: float
    centre_ne_m: tuple[float, float]
    radius_m: float
    direction: str


#: The plan reason the service gives the first plan of a new request (any other reason is a replan).
REQUEST_REASON = "request"


@dataclass(frozen=True, slots=True, kw_only=True)
class FlightArrays:
    """What the summary needs, local NED, vehicle clock in seconds."""

    vehicle_t_s: np.ndarray
    vehicle_pos_ned_m: np.ndarray  # (n, 3)
    vehicle_vel_ned_mps: np.ndarray  # (n, 3)
    setpoint_t_s: np.ndarray
    setpoint_pos_ned_m: np.ndarray  # (m, 3)
    setpoint_session: np.ndarray | None  # (m,) streaming session of each setpoint, if the flight said
    plans: tuple[PlanRecord, ...]
    target_centre_ne_m: tuple[float, float] | None
    target_radius_m: float | None
    event_kinds: tuple[str, ...]
    event_levels: tuple[str, ...]
    circles: tuple[CircleRecord, ...] = ()  # every target circle logged, in time order


def _num(x: Any) -> float:
    return math.nan if x is None else float(x)


def arrays_from_recording(rec: Recording) -> FlightArrays:
    veh = rec["world/vehicle"].temporal().rows_with("Points3D:positions") if "world/vehicle" in rec else None
    sp = rec["world/setpoints"].temporal().rows_with("Points3D:positions") if "world/setpoints" in rec else None
    plans = []
    for i in rec.plan_indices():
        e = rec[f"world/plans/{i}"].rows_with("plan_index")
        j = 0  # the row the plan was logged with (later rows only restyle it)
        col = e.columns

        def val(name: str, j: int = j, col: dict[str, Any] = col) -> Any:
            v = col.get(name, [None])[j]
            return v[0] if isinstance(v, list) and len(v) == 1 else v

        plans.append(
            PlanRecord(
                index=i,
                t_vehicle_s=float(e.t_vehicle_s[j]),
                t_start_vehicle_s=_num(val("t_start_vehicle_s")),
                reason=str(val("reason")),
                status=str(val("status")),
                length_m=_num(val("length_m")),
                duration_s=_num(val("duration_s")),
                gap=_num(val("gap")),
                solve_time_ms=_num(val("solve_time_ms")),
                north_m=np.asarray(col.get("samples_north_m", [None])[j] or [], dtype=float),
                east_m=np.asarray(col.get("samples_east_m", [None])[j] or [], dtype=float),
            )
        )
    centre: tuple[float, float] | None = None
    radius: float | None = None
    circles: list[CircleRecord] = []
    if "world/circles/target" in rec:
        c = rec["world/circles/target"]
        centre = (float(c.last("centre_north_m")), float(c.last("centre_east_m")))
        radius = float(c.last("radius_m"))
        rows = c.rows_with("centre_north_m")
        for j in range(len(rows)):

            def one(name: str, j: int = j, col: dict[str, Any] = rows.columns) -> Any:
                v = col.get(name, [None])[j]
                return v[0] if isinstance(v, list) and len(v) == 1 else v

            if rows.t_vehicle_s.size > j and one("centre_north_m") is not None:
                circles.append(
                    CircleRecord(
                        t_vehicle_s=float(rows.t_vehicle_s[j]),
                        centre_ne_m=(float(one("centre_north_m")), float(one("centre_east_m"))),
                        radius_m=float(one("radius_m")),
                        direction=str(one("direction")),
                    )
                )
        circles.sort(key=lambda x: x.t_vehicle_s)
    kinds: tuple[str, ...] = ()
    levels: tuple[str, ...] = ()
    if "events" in rec:
        ev = rec["events"]
        kinds = tuple(str(k[0]) if isinstance(k, list) else str(k) for k in ev.columns.get("kind", []) if k)
        levels = tuple(str(x[0]) for x in ev.columns.get("TextLog:level", []) if x)
    empty3 = np.empty((0, 3))
    return FlightArrays(
        vehicle_t_s=veh.t_vehicle_s if veh is not None else np.empty(0),
        vehicle_pos_ned_m=veh.array("Points3D:positions").reshape(-1, 3) if veh is not None else empty3,
        vehicle_vel_ned_mps=veh.array("velocity_ned_mps").reshape(-1, 3) if veh is not None else empty3,
        setpoint_t_s=sp.t_vehicle_s if sp is not None else np.empty(0),
        setpoint_pos_ned_m=sp.array("Points3D:positions").reshape(-1, 3) if sp is not None else empty3,
        setpoint_session=_sessions(sp),
        plans=tuple(plans),
        target_centre_ne_m=centre,
        target_radius_m=radius,
        event_kinds=kinds,
        event_levels=levels,
        circles=tuple(circles),
    )


def request_groups(plans: tuple[PlanRecord, ...]) -> list[list[PlanRecord]]:
    """The plans split by request: a plan with reason ``request`` starts a new group (a recording that starts
    with a replan, e.g. cut in the middle, puts it in a first group of its own)."""
    groups: list[list[PlanRecord]] = []
    for p in plans:
        if not groups or p.reason == REQUEST_REASON:
            groups.append([p])
        else:
            groups[-1].append(p)
    return groups


def _circle_for(a: FlightArrays, plan: PlanRecord) -> tuple[tuple[float, float], float] | None:
    """The target circle in force when ``plan`` was logged (the service logs it with the plan)."""
    chosen = None
    for c in a.circles:
        if c.t_vehicle_s <= plan.t_vehicle_s + 1e-6:
            chosen = c
    if chosen is None:
        return (
            (a.target_centre_ne_m, a.target_radius_m)
            if a.target_centre_ne_m is not None and a.target_radius_m is not None
            else None
        )
    return chosen.centre_ne_m, chosen.radius_m


def _shared(
    a: FlightArrays,
    group: list[PlanRecord],
    circle: tuple[tuple[float, float], float],
    t_end_s: float,
    sessions: list[int] | None,
) -> dict[str, Any]:
    """``flight_summary`` of one request: its last plan, its circle, the track and setpoints before t_end_s."""
    from companion.metrics import flight_summary

    last = group[-1]
    t, pos = a.vehicle_t_s, a.vehicle_pos_ned_m
    keep = t < t_end_s
    sp_keep = a.setpoint_t_s < t_end_s
    sp = a.setpoint_pos_ned_m
    return flight_summary(
        track_t_s=t[keep],
        track_north_m=pos[keep, 0],
        track_east_m=pos[keep, 1],
        t_plan_start_s=last.t_start_vehicle_s,
        t_arrival_s=last.t_start_vehicle_s + last.duration_s,
        circle_centre_ne_m=circle[0],
        circle_radius_m=circle[1],
        planned_length_m=_none(last.length_m),
        plan_north_m=last.north_m,
        plan_east_m=last.east_m,
        setpoint_t_s=a.setpoint_t_s,
        setpoint_session=sessions,
        solve_time_ms=_none(last.solve_time_ms),
        ref_t_s=a.setpoint_t_s[sp_keep] if sp.shape[0] == a.setpoint_t_s.size else None,
        ref_north_m=sp[sp_keep, 0] if sp.shape[0] == a.setpoint_t_s.size else None,
        ref_east_m=sp[sp_keep, 1] if sp.shape[0] == a.setpoint_t_s.size else None,
    )


def summary_from_arrays(a: FlightArrays) -> dict[str, Any]:
    """The report's numbers.

    The shared ones (``planned_length_m``, ``flown_length_m``, ``length_error_pct``, ``arrival_radius_error_m``,
    ``radius_error_max_m``, ``lap_s``, ``lap_completed``, ``solve_time_ms``, ``setpoint_interval_ms``, and the
    tracking numbers ``cross_track_m``, ``along_track_lag_s``, ``along_track_lag_m``, ``timed_error_m``,
    ``flown_length_path_m``, ``length_error_path_pct`` judged against the setpoints sent) come from the
    service's :func:`companion.metrics.flight_summary`, called as the demo calls it: the last request's last
    plan's start and arrival (``t_start + duration``), its length and solve time, its target circle, the vehicle
    track, and the setpoint times split into streaming sessions. ``requests`` holds the same numbers for every
    request on its own. Added here: ``plans``, ``replans`` (plans that are not a request's first), ``failsafes``
    (events of kind ``failsafe``), ``errors`` (ERROR events), ``setpoints``, ``first_plan_length_m``,
    ``solve_times_ms`` (every plan), ``time_on_circle_s`` (after arrival, within ``ON_CIRCLE_TOLERANCE_M``),
    ``transfer_start_s``, ``arrival_s``. Numbers that cannot be computed are None.
    """
    from companion.metrics import percentiles_ms

    groups = request_groups(a.plans)
    first = a.plans[0] if a.plans else None
    last_group = groups[-1] if groups else []
    last = last_group[-1] if last_group else None
    out: dict[str, Any] = {
        "plans": len(a.plans),
        "replans": sum(len(g) - 1 for g in groups),
        "failsafes": sum(1 for k in a.event_kinds if k == "failsafe"),
        "errors": sum(1 for lv in a.event_levels if lv == "ERROR"),
        "setpoints": len(a.setpoint_t_s),
        "first_plan_length_m": _none(first.length_m) if first else None,
        "solve_times_ms": [p.solve_time_ms for p in a.plans],
        "transfer_start_s": None,
        "arrival_s": None,
        "time_on_circle_s": None,
        "planned_length_m": _none(last.length_m) if last else None,
        "flown_length_m": None,
        "arrival_radius_error_m": None,
        "solve_time_ms": _none(last.solve_time_ms) if last else None,
        "requests": [],
    }
    sessions = None if a.setpoint_session is None else [int(x) for x in a.setpoint_session]
    if sessions is not None and len(a.setpoint_t_s) >= 2:
        d = np.diff(a.setpoint_t_s) * 1000.0
        out["setpoint_interval_ms"] = percentiles_ms(d[np.diff(sessions) == 0])
    else:
        out["setpoint_interval_ms"] = percentiles_ms(np.diff(a.setpoint_t_s) * 1000.0)
    t, pos = a.vehicle_t_s, a.vehicle_pos_ned_m
    if last is None or len(t) < 2:
        return out
    per_request: list[dict[str, Any]] = []
    for k, group in enumerate(groups):
        circle = _circle_for(a, group[-1])
        t_end = groups[k + 1][0].t_start_vehicle_s if k + 1 < len(groups) else math.inf
        entry: dict[str, Any] = {
            "request": k + 1,
            "plans": len(group),
            "replans": len(group) - 1,
            "transfer_start_s": group[0].t_start_vehicle_s,
            "arrival_s": group[-1].t_start_vehicle_s + group[-1].duration_s,
            "circle_centre_ne_m": list(circle[0]) if circle else None,
            "circle_radius_m": circle[1] if circle else None,
        }
        if circle is not None:
            try:
                entry.update(_shared(a, group, circle, t_end, sessions))
            except (ValueError, ZeroDivisionError, FloatingPointError) as exc:  # too short or odd for it
                entry["shared_summary_error"] = f"companion.metrics.flight_summary failed: {type(exc).__name__}: {exc}"
        entry.pop("setpoint_interval_ms", None)  # one stream for the whole flight: kept at the top level only
        per_request.append(entry)
    out["requests"] = per_request
    mine = per_request[-1]
    circle = _circle_for(a, last)
    t_arrive = last.t_start_vehicle_s + last.duration_s
    out["transfer_start_s"] = last_group[0].t_start_vehicle_s
    out["arrival_s"] = t_arrive
    if circle is None:
        return out
    if "shared_summary_error" in mine:
        out["shared_summary_error"] = mine["shared_summary_error"]
    else:
        shared = {
            k: v
            for k, v in mine.items()
            if k
            not in (
                "request",
                "plans",
                "replans",
                "transfer_start_s",
                "arrival_s",
                "circle_centre_ne_m",
                "circle_radius_m",
            )
        }
        out.update(shared)
    dist = np.hypot(pos[:, 0] - circle[0][0], pos[:, 1] - circle[0][1]) - circle[1]
    on = (t >= t_arrive) & (np.abs(dist) <= ON_CIRCLE_TOLERANCE_M)
    out["time_on_circle_s"] = float(np.sum(np.diff(t, append=t[-1])[on]))
    return out


def _none(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def _sessions(sp: Any) -> np.ndarray | None:
    if sp is None or "session" not in sp.columns:
        return None
    values = [v[0] if isinstance(v, list) and v else v for v in sp.columns["session"]]
    return np.array([-1 if v is None else int(v) for v in values], dtype=int)


def summary_from_recording(rec: Recording) -> dict[str, Any]:
    """Summary numbers from the recording alone."""
    return summary_from_arrays(arrays_from_recording(rec))


def stored_summary(rec: Recording) -> dict[str, Any] | None:
    """The summary the flight itself stored (``log_summary``), if any."""
    if "summary" not in rec:
        return None
    text = rec["summary"].last("TextDocument:text")
    if text is None:
        return None
    return json.loads(text)


def compare_summaries(
    computed: dict[str, Any], stored: dict[str, Any], *, rel_tol: float = 0.01, abs_tol: float = 0.5
) -> list[tuple[str, Any, Any, bool]]:
    """``(key, computed, stored, match)`` for every numeric key both have (nested dicts flattened with ``.``,
    lists of dicts with their index: ``requests.0.cross_track_m.mean``)."""

    def flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in d.items():
            if isinstance(v, dict):
                out.update(flat(v, f"{prefix}{k}."))
            elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):  # e.g. per request
                for i, x in enumerate(v):
                    out.update(flat(x, f"{prefix}{k}.{i}."))
            else:
                out[f"{prefix}{k}"] = v
        return out

    c, s = flat(computed), flat(stored)
    rows = []
    for key in sorted(set(c) & set(s)):
        cv, sv = c[key], s[key]
        if isinstance(cv, list) and isinstance(sv, list) and len(cv) == len(sv):
            ok = all(_close(x, y, rel_tol, abs_tol) for x, y in zip(cv, sv, strict=True))
        elif isinstance(cv, int | float | None) and isinstance(sv, int | float | None):
            ok = _close(cv, sv, rel_tol, abs_tol)
        else:
            continue
        rows.append((key, cv, sv, ok))
    return rows


def _close(x: Any, y: Any, rel_tol: float, abs_tol: float) -> bool:
    if x is None or y is None:
        return x is None and y is None
    try:
        fx, fy = float(x), float(y)
    except (TypeError, ValueError):
        return False
    if math.isnan(fx) and math.isnan(fy):
        return True
    return math.isclose(fx, fy, rel_tol=rel_tol, abs_tol=abs_tol)
