"""The flight's summary numbers, computed from a recording alone (pure once the arrays are read).

``arrays_from_recording(rec)`` pulls the arrays a summary needs out of a :class:`Recording`;
``summary_from_recording(rec)`` turns them into the summary dict, calling the service's pure
``companion.metrics.flight_summary`` for the shared numbers so that the report and the demo agree by
construction; the numbers only the report has (time on circle, replans, failsafes, ...) are added here.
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
    "FlightArrays",
    "arrays_from_recording",
    "compare_summaries",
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
    if "world/circles/target" in rec:
        c = rec["world/circles/target"]
        centre = (float(c.last("centre_north_m")), float(c.last("centre_east_m")))
        radius = float(c.last("radius_m"))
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
    )


def summary_from_arrays(a: FlightArrays) -> dict[str, Any]:
    """The report's numbers.

    The shared ones (``planned_length_m``, ``flown_length_m``, ``length_error_pct``, ``arrival_radius_error_m``,
    ``radius_error_max_m``, ``lap_s``, ``lap_completed``, ``solve_time_ms``, ``setpoint_interval_ms``) come from
    the service's :func:`companion.metrics.flight_summary`, called as the demo calls it: the last plan's start and
    arrival (``t_start + duration``), its length and solve time, the target circle, the vehicle track, and the
    setpoint times split into streaming sessions. Added here: ``plans``, ``replans``, ``failsafes`` (events of kind
    ``failsafe``), ``errors`` (ERROR events), ``setpoints``, ``first_plan_length_m``, ``solve_times_ms`` (every
    plan), ``time_on_circle_s`` (after arrival, within ``ON_CIRCLE_TOLERANCE_M``), ``transfer_start_s``,
    ``arrival_s``. Numbers that cannot be computed are None.
    """
    from companion.metrics import flight_summary, percentiles_ms

    first = a.plans[0] if a.plans else None
    last = a.plans[-1] if a.plans else None
    out: dict[str, Any] = {
        "plans": len(a.plans),
        "replans": max(len(a.plans) - 1, 0),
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
    }
    sessions = None if a.setpoint_session is None else [int(x) for x in a.setpoint_session]
    if sessions is not None and len(a.setpoint_t_s) >= 2:
        d = np.diff(a.setpoint_t_s) * 1000.0
        out["setpoint_interval_ms"] = percentiles_ms(d[np.diff(sessions) == 0])
    else:
        out["setpoint_interval_ms"] = percentiles_ms(np.diff(a.setpoint_t_s) * 1000.0)
    t, pos = a.vehicle_t_s, a.vehicle_pos_ned_m
    if last is None or a.target_centre_ne_m is None or a.target_radius_m is None or len(t) < 2:
        return out
    t_arrive = last.t_start_vehicle_s + last.duration_s
    out["transfer_start_s"] = first.t_start_vehicle_s if first else None
    out["arrival_s"] = t_arrive
    try:
        shared = flight_summary(
            track_t_s=t,
            track_north_m=pos[:, 0],
            track_east_m=pos[:, 1],
            t_plan_start_s=last.t_start_vehicle_s,
            t_arrival_s=t_arrive,
            circle_centre_ne_m=a.target_centre_ne_m,
            circle_radius_m=a.target_radius_m,
            planned_length_m=_none(last.length_m),
            plan_north_m=last.north_m,
            plan_east_m=last.east_m,
            setpoint_t_s=a.setpoint_t_s,
            setpoint_session=sessions,
            solve_time_ms=_none(last.solve_time_ms),
        )
    except (ValueError, ZeroDivisionError, FloatingPointError) as exc:  # a flight too short or odd for it
        out["shared_summary_error"] = f"companion.metrics.flight_summary failed: {type(exc).__name__}: {exc}"
    else:
        out.update(shared)
    dist = np.hypot(pos[:, 0] - a.target_centre_ne_m[0], pos[:, 1] - a.target_centre_ne_m[1]) - a.target_radius_m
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
    """``(key, computed, stored, match)`` for every numeric key both have (nested dicts flattened with ``.``)."""

    def flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in d.items():
            if isinstance(v, dict):
                out.update(flat(v, f"{prefix}{k}."))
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
