"""The flight's summary numbers, computed from a recording alone (pure once the arrays are read).

``arrays_from_recording(rec)`` pulls the arrays a summary needs out of a :class:`Recording`;
``summary_from_recording(rec)`` turns them into the summary dict. (To do: once the service's pure
``companion.metrics.flight_summary`` exists, call it here for the shared numbers so the report and the demo agree
by construction; the numbers only the report has, such as time on circle, replans and failsafes, stay here.)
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
        plans=tuple(plans),
        target_centre_ne_m=centre,
        target_radius_m=radius,
        event_kinds=kinds,
        event_levels=levels,
    )


def _path_length_m(pos_ne: np.ndarray) -> float:
    if len(pos_ne) < 2:
        return 0.0
    return float(np.sum(np.hypot(np.diff(pos_ne[:, 0]), np.diff(pos_ne[:, 1]))))


def _percentiles_ms(intervals_ms: np.ndarray) -> dict[str, float]:
    if len(intervals_ms) == 0:
        return {"p50": math.nan, "p99": math.nan, "max": math.nan}
    return {
        "p50": float(np.percentile(intervals_ms, 50)),
        "p99": float(np.percentile(intervals_ms, 99)),
        "max": float(np.max(intervals_ms)),
    }


def summary_from_arrays(a: FlightArrays) -> dict[str, Any]:
    """The report's numbers. Transfer = from the first plan's start to the last plan's arrival
    (``t_start + duration``); the arrival radius error is the distance to the target circle one lap after
    arrival (or at the last sample, if the flight ended sooner)."""
    out: dict[str, Any] = {}
    first = a.plans[0] if a.plans else None
    last = a.plans[-1] if a.plans else None
    out["plans"] = len(a.plans)
    out["replans"] = max(len(a.plans) - 1, 0)
    out["failsafes"] = sum(1 for k in a.event_kinds if k == "failsafe")
    out["errors"] = sum(1 for lv in a.event_levels if lv == "ERROR")
    out["planned_length_m"] = first.length_m if first else math.nan
    out["final_plan_length_m"] = last.length_m if last else math.nan
    out["solve_time_ms"] = [p.solve_time_ms for p in a.plans]
    intervals = np.diff(a.setpoint_t_s) * 1000.0
    out["setpoint_interval_ms"] = _percentiles_ms(intervals)
    out["setpoints"] = len(a.setpoint_t_s)
    pos, t = a.vehicle_pos_ned_m, a.vehicle_t_s
    out["flown_length_m"] = math.nan
    out["arrival_radius_error_m"] = math.nan
    out["time_on_circle_s"] = math.nan
    if first is not None and last is not None and len(t) >= 2:
        t0 = first.t_start_vehicle_s
        t_arrive = last.t_start_vehicle_s + last.duration_s
        out["transfer_start_s"] = t0
        out["arrival_s"] = t_arrive
        during = (t >= t0) & (t <= t_arrive)
        out["flown_length_m"] = _path_length_m(pos[during, :2])
        if a.target_centre_ne_m is not None and a.target_radius_m is not None:
            c = np.asarray(a.target_centre_ne_m)
            dist = np.hypot(pos[:, 0] - c[0], pos[:, 1] - c[1]) - a.target_radius_m
            after = t >= t_arrive
            if np.any(after):
                speed = np.hypot(a.vehicle_vel_ned_mps[after, 0], a.vehicle_vel_ned_mps[after, 1])
                lap_s = 2.0 * math.pi * a.target_radius_m / max(float(np.median(speed)), 1e-6)
                k = min(int(np.searchsorted(t, t_arrive + lap_s)), len(t) - 1)
                out["arrival_radius_error_m"] = float(abs(dist[k]))
                on = after & (np.abs(dist) <= ON_CIRCLE_TOLERANCE_M)
                dt = np.diff(t, append=t[-1])
                out["time_on_circle_s"] = float(np.sum(dt[on]))
    return out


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
        elif isinstance(cv, int | float) and isinstance(sv, int | float):
            ok = _close(cv, sv, rel_tol, abs_tol)
        else:
            continue
        rows.append((key, cv, sv, ok))
    return rows


def _close(x: Any, y: Any, rel_tol: float, abs_tol: float) -> bool:
    try:
        fx, fy = float(x), float(y)
    except (TypeError, ValueError):
        return False
    if math.isnan(fx) and math.isnan(fy):
        return True
    return math.isclose(fx, fy, rel_tol=rel_tol, abs_tol=abs_tol)
