"""Post-flight report from a recording alone: matplotlib PNGs and a Markdown summary.

``write_report(recording_path, out_dir)`` writes ``map.png`` (planned vs flown path, circles, top-down NED with
north up), ``limits.png`` (speed, body-frame accelerations and curvature against their limits),
``solve_times.png`` (solve time and optimality gap per plan) and ``summary.md`` (the numbers, and a
cross-check against the summary the flight stored with ``log_summary``).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from companion.recording._reader import Recording, read_recording
from companion.recording._summary import (
    arrays_from_recording,
    compare_summaries,
    stored_summary,
    summary_from_arrays,
)

__all__ = ["Report", "write_report"]

PNG_NAMES = ("map.png", "limits.png", "solve_times.png")


@dataclass(frozen=True, slots=True)
class Report:
    out_dir: Path
    files: tuple[Path, ...]
    summary: dict[str, Any]
    stored: dict[str, Any] | None
    checks: tuple[tuple[str, Any, Any, bool], ...]

    @property
    def mismatches(self) -> list[str]:
        return [key for key, _, _, ok in self.checks if not ok]


def write_report(recording: str | os.PathLike[str] | Recording, out_dir: str | os.PathLike[str]) -> Report:
    import matplotlib

    matplotlib.use("Agg")
    rec = recording if isinstance(recording, Recording) else read_recording(recording)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    arrays = arrays_from_recording(rec)
    summary = summary_from_arrays(arrays)
    stored = stored_summary(rec)
    checks = tuple(compare_summaries(summary, stored)) if stored else ()
    files = [
        _plot_map(rec, arrays, out / "map.png"),
        _plot_limits(rec, out / "limits.png"),
        _plot_solve_times(arrays, out / "solve_times.png"),
    ]
    md = out / "summary.md"
    md.write_text(_markdown(rec, summary, stored, checks))
    (out / "summary.json").write_text(json.dumps(summary, indent=2, sort_keys=True, default=str) + "\n")
    files += [md, out / "summary.json"]
    return Report(out, tuple(files), summary, stored, checks)


def _plot_map(rec: Recording, a: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 8))
    for name, colour in (("initial", "tab:blue"), ("target", "tab:red")):
        entity = f"world/circles/{name}"
        if entity in rec:
            c = rec[entity]
            cn, ce, r = (float(c.last(k)) for k in ("centre_north_m", "centre_east_m", "radius_m"))
            th = np.linspace(0, 2 * math.pi, 361)
            ax.plot(ce + r * np.sin(th), cn + r * np.cos(th), color=colour, lw=1, ls="--", label=f"{name} circle")
    for p in a.plans:
        if len(p.north_m):
            last = p is a.plans[-1]
            ax.plot(
                p.east_m,
                p.north_m,
                color="tab:green" if last else "0.6",
                lw=2.5 if last else 1,
                label=f"plan {p.index} ({p.reason})" + (" active" if last else ""),
            )
    if len(a.vehicle_pos_ned_m):
        ax.plot(a.vehicle_pos_ned_m[:, 1], a.vehicle_pos_ned_m[:, 0], color="tab:orange", lw=1.5, label="flown")
        ax.plot(a.vehicle_pos_ned_m[0, 1], a.vehicle_pos_ned_m[0, 0], "o", color="tab:orange")
    if "world/target" in rec:
        t = rec["world/target"].rows_with("north_m")
        if len(t):
            ax.plot(t.array("east_m"), t.array("north_m"), "x", color="m", label="target")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=8)
    ax.set_title("planned vs flown (local NED, north up)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _series(rec: Recording, entity: str) -> tuple[np.ndarray, np.ndarray]:
    if entity not in rec:
        return np.empty(0), np.empty((0, 0))
    e = rec[entity].temporal().rows_with("Scalars:scalars")
    values = e.array("Scalars:scalars")
    if values.ndim == 1:
        values = values[:, None]
    return e.t_vehicle_s, values


def _plot_limits(rec: Recording, path: Path) -> Path:
    import matplotlib.pyplot as plt

    panels = (
        ("metrics/speed", "horizontal speed (m/s)", ("vehicle", "setpoint"), (2, 3)),
        ("metrics/accel_body_x", "body x accel (m/s²)", ("setpoint", "vehicle"), (2, 3)),
        ("metrics/accel_body_y", "body y accel (m/s²)", ("setpoint", "vehicle"), (2, 3)),
        ("metrics/curvature", "curvature (1/m)", ("setpoint", "vehicle"), (2, 3)),
    )
    fig, axes = plt.subplots(len(panels), 1, figsize=(10, 10), sharex=True)
    for ax, (entity, label, names, limit_cols) in zip(axes, panels, strict=True):
        t, v = _series(rec, entity)
        if len(t):
            for col, name in enumerate(names):
                ok = np.isfinite(v[:, col])
                ax.plot(t[ok], v[ok, col], lw=1, label=name)
            for col in limit_cols:
                ok = np.isfinite(v[:, col])
                if np.any(ok):
                    ax.plot(t[ok], v[ok, col], color="k", lw=1, ls="--")
            ax.plot([], [], color="k", ls="--", label="limit")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("vehicle time (s)")
    fig.suptitle("values against their limits")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _plot_solve_times(a: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    idx = [p.index for p in a.plans]
    ax1.bar(idx, [p.solve_time_ms if math.isfinite(p.solve_time_ms) else 0.0 for p in a.plans], color="tab:blue")
    ax1.set_xlabel("plan")
    ax1.set_ylabel("solve time (ms)")
    ax1.set_xticks(idx)
    ax2.bar(idx, [p.gap if math.isfinite(p.gap) else 0.0 for p in a.plans], color="tab:green")
    ax2.set_xlabel("plan")
    ax2.set_ylabel("optimality gap")
    ax2.set_xticks(idx)
    for ax in (ax1, ax2):
        ax.grid(True, axis="y", alpha=0.3)
    fig.suptitle("planner: solve time and gap per plan")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _fmt(x: Any) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, float):
        return "n/a" if math.isnan(x) else f"{x:.3f}".rstrip("0").rstrip(".") if abs(x) < 1e6 else f"{x:.4g}"
    if isinstance(x, list):
        return ", ".join(_fmt(v) for v in x)
    return str(x)


def _stats(d: Any) -> str:
    if not isinstance(d, dict):
        return "n/a"
    return " / ".join(_fmt(d.get(k)) for k in ("mean", "p95", "max"))


def _requests_table(reqs: list[dict[str, Any]]) -> list[str]:
    """One row per request (each with its own plans and circle); nothing for a single-request flight."""
    if len(reqs) < 2:
        return []
    lines = [
        "",
        f"### {len(reqs)} requests, each on its own",
        "",
        "| request | plans (replans) | circle centre / radius | planned / flown along path | "
        "cross-track mean / p95 | lag mean | arrival radius error | lap completed |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in reqs:
        c = r.get("circle_centre_ne_m")
        circle = f"({_fmt(c[0])}, {_fmt(c[1])}) / {_fmt(r.get('circle_radius_m'))} m" if c else "n/a"
        xt = r.get("cross_track_m") or {}
        lag = r.get("along_track_lag_s") or {}
        lines.append(
            f"| {r['request']} | {r['plans']} ({r['replans']}) | {circle} | {_fmt(r.get('planned_length_m'))} / "
            f"{_fmt(r.get('flown_length_path_m'))} m | {_fmt(xt.get('mean'))} / {_fmt(xt.get('p95'))} m | "
            f"{_fmt(lag.get('mean'))} s | {_fmt(r.get('arrival_radius_error_m'))} m | "
            f"{_fmt(r.get('lap_completed'))} |"
        )
    return lines


def _markdown(
    rec: Recording,
    s: dict[str, Any],
    stored: dict[str, Any] | None,
    checks: tuple[tuple[str, Any, Any, bool], ...],
) -> str:
    iv = s["setpoint_interval_ms"]
    lines = [
        f"# Flight report: `{os.path.basename(rec.path)}`",
        "",
        f"Recording id `{rec.recording_id}` (application `{rec.application_id}`); every number below is computed",
        "from the recording alone (vehicle clock).",
        "",
        "| quantity | value |",
        "|---|---|",
        f"| transfer length planned (active plan) | {_fmt(s.get('planned_length_m'))} m |",
        f"| transfer length planned (first plan) | {_fmt(s.get('first_plan_length_m'))} m |",
        f"| transfer length flown | {_fmt(s.get('flown_length_m'))} m ({_fmt(s.get('length_error_pct'))} %) |",
        f"| arrival radius error (last quarter of the first lap) | {_fmt(s.get('arrival_radius_error_m'))} m |",
        f"| largest radius error over that lap | {_fmt(s.get('radius_error_max_m'))} m |",
        f"| transfer length flown along the path (lag-compensated) | {_fmt(s.get('flown_length_path_m'))} m "
        f"({_fmt(s.get('length_error_path_pct'))} %) |",
        f"| cross-track error (distance to the path) mean / p95 / max | {_stats(s.get('cross_track_m'))} m |",
        f"| along-track lag behind the timed setpoint mean / p95 / max | {_stats(s.get('along_track_lag_s'))} s "
        f"({_stats(s.get('along_track_lag_m'))} m) |",
        f"| distance to the timed setpoint mean / p95 / max | {_stats(s.get('timed_error_m'))} m |",
        f"| lap completed | {_fmt(s.get('lap_completed'))} |",
        f"| time on circle (within ±10 m, after arrival) | {_fmt(s.get('time_on_circle_s'))} s |",
        f"| setpoints | {s['setpoints']} |",
        f"| setpoint interval p50 / p99 / max (vehicle clock, within a stream) | {_fmt(iv.get('p50'))} / "
        f"{_fmt(iv.get('p99'))} / {_fmt(iv.get('max'))} ms |",
        f"| plans / replans | {s['plans']} / {s['replans']} |",
        f"| failsafes | {s['failsafes']} |",
        f"| error events | {s['errors']} |",
        f"| solve time per plan | {_fmt(s['solve_times_ms'])} ms |",
        *(
            [f"| **could not compute the shared numbers** | {s['shared_summary_error']} |"]
            if s.get("shared_summary_error")
            else []
        ),
        *_requests_table(s.get("requests") or []),
        "",
        "Plots: `map.png` (planned vs flown), `limits.png` (speed, accelerations, curvature vs limits),",
        "`solve_times.png`.",
        "",
        "## Cross-check against the summary stored by the flight",
        "",
    ]
    if stored is None:
        lines.append("The recording holds no stored summary (the flight did not call `log_summary`).")
    elif not checks:
        lines.append("The stored summary has no numbers in common with these (did the flight end early?).")
    else:
        bad = [c for c in checks if not c[3]]
        lines.append(
            f"{len(checks) - len(bad)} of {len(checks)} shared numbers match (1% or 0.5 absolute)."
            + (" **Mismatches: " + ", ".join(c[0] for c in bad) + "**" if bad else "")
        )
        lines += ["", "| key | from recording | stored | match |", "|---|---|---|---|"]
        lines += [f"| {k} | {_fmt(c)} | {_fmt(v)} | {'yes' if ok else '**no**'} |" for k, c, v, ok in checks]
    return "\n".join(lines) + "\n"
