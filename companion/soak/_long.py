"""The long soak: a moving-target mission (FOLLOW_TARGET) flown in lockstep, with the service's resources sampled.

The PX4 copter of the fault matrix is put on a 50 m circle by the companion; then a ground station sends
FOLLOW_TARGET at 5 Hz of vehicle time for a target that walks around a 200 m square at 1 m/s, so the companion
replans as the circle's centre moves, for ``duration_s`` of vehicle time. Every 30 s of vehicle time it samples
this process's resident memory (``/proc/self/status`` VmRSS), its asyncio task count and its open file
descriptors (``/proc/self/fd``), and the simulator's memory. "Flat" means the last third's median is within 10 %
(memory) or 2 (tasks, files) of the first third's; no error may be logged.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["long_soak"]

SAMPLE_EVERY_S = 30.0


def _rss_kib(pid: int | str = "self") -> int:
    with contextlib.suppress(OSError):
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return -1


def _target_ne(t_s: float) -> tuple[float, float, float, float]:
    """A target walking a 200 m square anticlockwise at 1 m/s about (0, 150): position and velocity, NED m."""
    side, v = 200.0, 1.0
    s = (t_s * v) % (4 * side)
    leg, x = int(s // side), s % side
    corners = [(-100.0, 50.0), (-100.0, 250.0), (100.0, 250.0), (100.0, 50.0)]
    (n0, e0), (n1, e1) = corners[leg], corners[(leg + 1) % 4]
    f = x / side
    return n0 + (n1 - n0) * f, e0 + (e1 - e0) * f, (n1 - n0) / side * v, (e1 - e0) / side * v


def _flat(values: list[float], tol_rel: float = 0.1, tol_abs: float = 0.0) -> bool:
    if len(values) < 3:
        return True
    k = max(1, len(values) // 3)
    a, b = statistics.median(values[:k]), statistics.median(values[-k:])
    return b <= a * (1 + tol_rel) + tol_abs


async def long_soak(
    duration_s: float, out_dir: str, *, log: Callable[[str], None] = lambda text: None
) -> dict[str, Any]:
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

    moving = COPTER_LIMITS  # (v_min 0: the request starts from a hover)
    samples: list[dict[str, float]] = []
    result: dict[str, Any] = {"duration_s": duration_s, "ok": False, "failure": None}
    wall0 = time.monotonic()
    try:
        async with flight(
            flavor="px4",
            vehicle="copter",
            speedup=20.0,
            lockstep=True,
            limits=COPTER_AIRFRAME,
            service_limits=moving,
            default_speed_mps=SPEED_MPS,
            replan_period_s=10.0,
            centre_moved_m=10.0,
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
                    samples.append(
                        {
                            "t_s": t,
                            "rss_kib": _rss_kib(),
                            "sim_rss_kib": _rss_kib(fl.proc.pid),
                            "tasks": len(asyncio.all_tasks()),
                            "fds": len(os.listdir("/proc/self/fd")),
                            "plans": core.plan_index,
                            "state": core.state.value,
                        }
                    )
                    next_sample += SAMPLE_EVERY_S
                if svc.now_s() >= next_progress:
                    s = samples[-1]
                    log(
                        f"t {t:.0f}/{duration_s:.0f} s: rss {s['rss_kib']} KiB, tasks {s['tasks']}, fds {s['fds']}, "
                        f"plans {core.plan_index}, {core.state.value}"
                    )
                    next_progress += 60.0
                if core.state is not ControlState.ACTIVE:
                    raise DemoFailed(f"control lost at t {t:.0f} s: {[x.text for x in svc.events[-3:]]}")
                await _vehicle_wait(fl, 0.2)
            errors = [x.text for x in svc.events if x.level == "error"]
            result.update(plans=core.plan_index, errors=errors[:10], n_errors=len(errors))
    except Exception as exc:  # the report says what went wrong, whatever it was
        result["failure"] = f"{type(exc).__name__}: {exc}"
    result["wall_s"] = time.monotonic() - wall0
    result["samples"] = samples
    flat = {
        k: _flat([s[k] for s in samples], *((0.1, 0.0) if "rss" in k else (0.0, 2.0)))
        for k in ("rss_kib", "sim_rss_kib", "tasks", "fds")
    }
    result["flat"] = flat
    result["ok"] = result["failure"] is None and not result.get("n_errors") and all(flat.values())
    first, last = (samples[0], samples[-1]) if samples else ({}, {})
    result["summary"] = (
        f"companion soak: {duration_s / 60:.0f} min of vehicle time in {result['wall_s'] / 60:.1f} min wall, "
        f"{result.get('plans', 0)} plans, {result.get('n_errors', 'n/a')} errors logged; "
        f"rss {first.get('rss_kib')} -> {last.get('rss_kib')} KiB, tasks {first.get('tasks')} -> {last.get('tasks')}, "
        f"fds {first.get('fds')} -> {last.get('fds')}, simulator rss {first.get('sim_rss_kib')} -> "
        f"{last.get('sim_rss_kib')} KiB; flat: {all(flat.values())}"
        + (f"; FAILED: {result['failure']}" if result["failure"] else "")
    )
    await asyncio.to_thread(_write, Path(out_dir), result)
    return result


def _write(out: Path, result: dict[str, Any]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "soak-long.json").write_text(json.dumps(result, indent=2, default=str) + "\n")
