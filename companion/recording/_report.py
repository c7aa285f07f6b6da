"""Post-flight report from a recording alone: matplotlib PNGs and a Markdown summary.

``write_report(recording_path, out_dir)`` writes ``map.png`` (planned vs flown path, circles, top-down NED with
north up), ``limits.png`` (speed, body-frame accelerations and curvature against their limits),
``solve_times.png`` (solve time and gap to the lower bound in percent per plan; one plan's numbers as text)
and ``summary.md`` (the numbers, and a
cross-check against the summary the flight stored with ``log_summary``).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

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
    from companion.recording._figures import limits_figure, map_figure, planner_figure  # matplotlib: [report]

    rec = recording if isinstance(recording, Recording) else read_recording(recording)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    arrays = arrays_from_recording(rec)
    summary = summary_from_arrays(arrays)
    stored = stored_summary(rec)
    checks = tuple(compare_summaries(summary, stored)) if stored else ()
    files = [
        _save(map_figure(rec, arrays), out / "map.png", dpi=100),
        _save(limits_figure(rec, arrays), out / "limits.png", dpi=100),
        _save(planner_figure(rec, arrays), out / "solve_times.png", dpi=100),
    ]
    md = out / "summary.md"
    md.write_text(_markdown(rec, summary, stored, checks))
    (out / "summary.json").write_text(json.dumps(summary, indent=2, sort_keys=True, default=str) + "\n")
    files += [md, out / "summary.json"]
    return Report(out, tuple(files), summary, stored, checks)


def _save(fig: Any, path: Path, dpi: int) -> Path:
    fig.savefig(path, dpi=dpi)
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
