"""The long soak: a moving-target mission (FOLLOW_TARGET) flown in lockstep, with the service's resources sampled.

The PX4 copter of the fault matrix is put on a 50 m circle by the companion; then a ground station sends
FOLLOW_TARGET at 5 Hz of vehicle time for a target that walks around a 200 m square at 1 m/s, so the companion
replans as the circle's centre moves (every 10 s, or once it moved 10 m), for ``duration_s`` of vehicle time.
Every 30 s of vehicle time it samples this process's resident memory (``/proc/self/status`` VmRSS), its asyncio
task count and its open file descriptors (``/proc/self/fd``), the simulator's memory, and how far the vehicle is
from the target's circle.

**Flat** (:func:`_flat`): the median of the last third of the samples is at most the first third's plus
:data:`RSS_GROWTH_MAX` (10 %, about 5 MiB of a 50 MiB process) for memory, and plus :data:`COUNT_GROWTH_MAX`
(2) for tasks and open files. Medians of thirds, so that one sample taken while a plan's arrays are alive (or a
socket is being replaced) does not decide; a leak of a plan's worth per replan (180 replans in 30 min) shows.
**No error logged**: every record of level ERROR or above from the service's loggers (``companion.*``) during
the whole flight is counted as it is logged (the service keeps only its last 1000 events in memory).

**The replans' limits.** The copter plans with its own limits (``COPTER_LIMITS``: ``v_min = 0``, ``r_min = 0``,
as a PX4 or ArduCopter user configures it). Each replan starts on or near the previous circle, moving almost
along the new one, 0-20 m from it. Those starts used to fail with ``r_min = 0`` ("no feasible transfer found
within the solver's iteration or time budget", "the shooting solve found no feasible final time"; 7 of 34 plans
in 5 min, then after a first fix 2 of 33 in 5 min and 3 of 95 in 15 min), so the soak planned with ``r_min``
12.5 m (the radius the 2 m/s^2 lateral box turns at the orbit's 5 m/s) until the planner was fixed for them
(``companion.planner._hover``, ``companion.planner._hover_join``; reproducers in
``tests/test_planner_copter_follow.py`` and ``docs/reliability.md``). ``long_soak(r_min_m=...)`` still flies it
with another turn radius.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import os
import statistics
import time
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

__all__ = ["long_soak"]

SAMPLE_EVERY_S = 30.0
#: Flat memory: the last third's median at most this much (relative) above the first third's.
RSS_GROWTH_MAX = 0.10
#: Flat task and file counts: the last third's median at most this many above the first third's.
COUNT_GROWTH_MAX = 2.0
#: The target's walking speed, m/s (a person), and the companion's replan policy for it.
TARGET_SPEED_MPS = 1.0
REPLAN_PERIOD_S = 10.0
CENTRE_MOVED_M = 10.0


def _rss_kib(pid: int | str = "self") -> int:
    with contextlib.suppress(OSError):
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return -1


def _target_ne(t_s: float) -> tuple[float, float, float, float]:
    """A target walking a 200 m square anticlockwise at 1 m/s about (0, 150): position and velocity, NED m."""
    side, v = 200.0, TARGET_SPEED_MPS
    s = (t_s * v) % (4 * side)
    leg, x = int(s // side), s % side
    corners = [(-100.0, 50.0), (-100.0, 250.0), (100.0, 250.0), (100.0, 50.0)]
    (n0, e0), (n1, e1) = corners[leg], corners[(leg + 1) % 4]
    f = x / side
    return n0 + (n1 - n0) * f, e0 + (e1 - e0) * f, (n1 - n0) / side * v, (e1 - e0) / side * v


def _flat(values: list[float], tol_rel: float = RSS_GROWTH_MAX, tol_abs: float = 0.0) -> bool:
    """True when the last third's median is at most ``tol_rel`` (relative) plus ``tol_abs`` above the first
    third's (fewer than 3 samples: True, nothing to compare)."""
    if len(values) < 3:
        return True
    k = max(1, len(values) // 3)
    a, b = statistics.median(values[:k]), statistics.median(values[-k:])
    return b <= a * (1 + tol_rel) + tol_abs


class _LogTally(logging.Handler):
    """Counts the records of each level and keeps the first texts of the warnings and errors."""

    def __init__(self, keep: int = 10) -> None:
        super().__init__(logging.DEBUG)
        self.counts: dict[str, int] = {}
        self.texts: dict[str, list[str]] = {"error": [], "warning": []}
        self.keep = keep

    def emit(self, record: logging.LogRecord) -> None:
        level = "error" if record.levelno >= logging.ERROR else record.levelname.lower()
        self.counts[level] = self.counts.get(level, 0) + 1
        kept = self.texts.get(level)
        if kept is not None and len(kept) < self.keep:
            kept.append(record.getMessage())


@contextlib.contextmanager
def _tally(logger_name: str = "companion") -> Iterator[_LogTally]:
    """A :class:`_LogTally` on ``logger_name`` (its level lowered to WARNING if it was higher) for the block."""
    logger = logging.getLogger(logger_name)
    handler, level = _LogTally(), logger.level
    logger.addHandler(handler)
    if logger.getEffectiveLevel() > logging.WARNING:
        logger.setLevel(logging.WARNING)
    try:
        yield handler
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)


def _figures(samples: list[dict[str, float]], key: str) -> dict[str, float | None]:
    """Start, end and max of ``key``, and its rate of change over the last third of the samples, per hour of
    vehicle time (a leak that the medians of :func:`_flat` do not yet show, shows here)."""
    vals = [s[key] for s in samples]
    if not vals:
        return {"start": None, "end": None, "max": None, "last_third_per_h": None}
    last = samples[-max(2, len(samples) // 3) :] if len(samples) >= 2 else samples
    dt_s = last[-1]["t_s"] - last[0]["t_s"]
    rate = (last[-1][key] - last[0][key]) / dt_s * 3600.0 if dt_s > 0 else None
    return {"start": vals[0], "end": vals[-1], "max": max(vals), "last_third_per_h": rate}


async def long_soak(
    duration_s: float,
    out_dir: str,
    *,
    log: Callable[[str], None] = lambda text: None,
    r_min_m: float | None = None,
    planner: str | None = None,
) -> dict[str, Any]:
    """Fly the mission for ``duration_s`` s of vehicle time; writes ``out_dir/soak-long.json``, returns its dict.

    ``r_min_m``: the turn radius the copter plans with (None: its own, ``COPTER_LIMITS.r_min_m``, 0); ``planner``: the
    service's planner path (``module:function``, None: the service's default)."""
    from companion.service import ControlState
    from companion.service.demo import (
        COPTER_AIRFRAME,
        COPTER_LIMITS,
        DemoFailed,
        _until,
        flight,
        request_orbit,
        takeoff,
    )
    from companion.soak._cells import ALTITUDE_M, RADIUS_M, SPEED_MPS, _vehicle_wait

    # v_min 0: the first request starts from a hover; r_min: see the module header
    moving = COPTER_LIMITS if r_min_m is None else replace(COPTER_LIMITS, r_min_m=r_min_m)
    samples: list[dict[str, float]] = []
    result: dict[str, Any] = {
        "duration_s": duration_s,
        "ok": False,
        "failure": None,
        "limits": moving.to_dict(),
        "flat_rule": f"last third's median <= first third's + {RSS_GROWTH_MAX:.0%} (memory), "
        f"+ {COUNT_GROWTH_MAX:g} (tasks, open files)",
    }
    wall0 = time.monotonic()
    with _tally() as tally:
        try:
            async with flight(
                flavor="px4",
                vehicle="copter",
                speedup=20.0,
                lockstep=True,
                limits=COPTER_AIRFRAME,
                service_limits=moving,
                default_speed_mps=SPEED_MPS,
                replan_period_s=REPLAN_PERIOD_S,
                centre_moved_m=CENTRE_MOVED_M,
                planner=planner,
            ) as fl:
                svc, core = fl.service, fl.core
                await takeoff(fl, ALTITUDE_M)
                n, e, vn, ve = _target_ne(0.0)
                fl.gcs.follow_target(n, e, vn, ve, timestamp_ms=int(svc.now_s() * 1000), peers=fl.comp)
                if await request_orbit(fl, (n, e), RADIUS_M, speed_mps=SPEED_MPS) != 0:
                    raise DemoFailed(f"orbit refused: {core.last_refusal}")
                await _until(lambda: core.state is ControlState.ACTIVE, 120.0, "control")
                t0 = svc.now_s()
                next_sample = t0
                next_progress = t0 + 60.0
                while svc.now_s() - t0 < duration_s:
                    t = svc.now_s() - t0
                    n, e, vn, ve = _target_ne(t)
                    fl.gcs.follow_target(n, e, vn, ve, timestamp_ms=int(svc.now_s() * 1000), peers=fl.comp)
                    if svc.now_s() >= next_sample:
                        p = core.vehicle.position_ned_m
                        off = math.nan if p is None else abs(math.hypot(p[0] - n, p[1] - e) - RADIUS_M)
                        samples.append(
                            {
                                "t_s": t,
                                "rss_kib": _rss_kib(),
                                "sim_rss_kib": _rss_kib(fl.proc.pid),
                                "tasks": len(asyncio.all_tasks()),
                                "fds": len(os.listdir("/proc/self/fd")),
                                "plans": core.plan_index,
                                "off_target_circle_m": off,
                                "state": core.state.value,
                            }
                        )
                        next_sample += SAMPLE_EVERY_S
                    if svc.now_s() >= next_progress:
                        s = samples[-1]
                        log(
                            f"t {t:.0f}/{duration_s:.0f} s: rss {s['rss_kib']} KiB, tasks {s['tasks']}, "
                            f"fds {s['fds']}, plans {core.plan_index}, failed {core.stats.plans_failed}, "
                            f"errors {tally.counts.get('error', 0)}, {s['off_target_circle_m']:.1f} m off the "
                            f"target's circle, {core.state.value}"
                        )
                        next_progress += 60.0
                    if core.state is not ControlState.ACTIVE:
                        raise DemoFailed(f"control lost at t {t:.0f} s: {[x.text for x in svc.events[-3:]]}")
                    await _vehicle_wait(fl, 0.2)
                result.update(plans=core.plan_index, replans=core.stats.replans, plans_failed=core.stats.plans_failed)
        except Exception as exc:  # the report says what went wrong, whatever it was
            result["failure"] = f"{type(exc).__name__}: {exc}"
    result.update(
        n_errors=tally.counts.get("error", 0),
        errors=tally.texts["error"],
        n_warnings=tally.counts.get("warning", 0),
        warnings=tally.texts["warning"],
    )
    result["wall_s"] = time.monotonic() - wall0
    result["samples"] = samples
    flat = {
        k: _flat([s[k] for s in samples], *((RSS_GROWTH_MAX, 0.0) if "rss" in k else (0.0, COUNT_GROWTH_MAX)))
        for k in ("rss_kib", "sim_rss_kib", "tasks", "fds")
    }
    result["flat"] = flat
    result["figures"] = {k: _figures(samples, k) for k in ("rss_kib", "sim_rss_kib", "tasks", "fds")}
    offs = [s["off_target_circle_m"] for s in samples if math.isfinite(s["off_target_circle_m"])]
    result["off_target_circle_m"] = (
        {"median": statistics.median(offs), "max": max(offs)} if offs else {"median": None, "max": None}
    )
    result["ok"] = result["failure"] is None and not result["n_errors"] and all(flat.values())
    f = result["figures"]

    def fig(key: str) -> str:
        rate = f[key]["last_third_per_h"]
        per_h = "" if rate is None else f", {rate:+.0f}/h over the last third"
        return f"{f[key]['start']} -> {f[key]['end']} (max {f[key]['max']}{per_h})"

    result["summary"] = (
        f"companion soak: {duration_s / 60:.0f} min of vehicle time in {result['wall_s'] / 60:.1f} min wall, "
        f"{result.get('plans', 0)} plans ({result.get('replans', 0)} replans, {result.get('plans_failed', 0)} "
        f"failed), {result['n_errors']} errors and {result['n_warnings']} warnings logged; rss {fig('rss_kib')} "
        f"KiB, tasks {fig('tasks')}, fds {fig('fds')}, simulator rss {fig('sim_rss_kib')} KiB; "
        f"flat ({result['flat_rule']}): {all(flat.values())}; ok: {result['ok']}"
        + (f"; FAILED: {result['failure']}" if result["failure"] else "")
    )
    await asyncio.to_thread(_write, Path(out_dir), result)
    return result


def _write(out: Path, result: dict[str, Any]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "soak-long.json").write_text(json.dumps(result, indent=2, default=str) + "\n")
