"""One flight per fault cell, through the fault-injecting relay, in lockstep (issue 13's fault matrix).

Every cell is the same mission: a PX4 copter (the simulator as a subprocess, the service in this process, the
relay between them in this process, all on loopback UDP) takes off to 30 m, flies the autopilot's own orbit of
50 m about home at 5 m/s, and is then asked (DO_ORBIT to the companion) for a 50 m circle centred 150 m east,
either direction; it flies the transfer and one lap. Then a second request (back onto the circle about home) is
sent, and the cell records whether the companion took control again. The relay applies the cell's faults to the
link between the service and the autopilot only (the ground station talks to both directly), in simulation
time: with the simulator as lockstep time master, a cell's outcome does not depend on how busy the machine is.

A cell passes when the transfer **completed** (on the target circle: radius error < 10 m after one lap; the
flown length against the plan is reported, not judged: the simulated copter's lag shortens it in the clean cell
too) or was **safely held**: the companion stopped and the vehicle is in a hold mode of its own
(PX4's AUTO.LOITER: the companion's hold command, or the autopilot's offboard-loss failsafe), airborne and armed.
"""

from __future__ import annotations

import contextlib
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from companion.errors import CompanionError
from sitl_bridge.relay import FaultConfig, Relay

__all__ = ["FULL_MATRIX", "QUICK_MATRIX", "Cell", "fly_cell", "longest_gap_s"]

MSG_SET_POSITION_TARGET_LOCAL_NED = 84
#: Modes the autopilot flies on its own: a hold, or the orbit it was flying before the request (the companion
#: never took control).
HOLD_MODES = frozenset({"AUTO.LOITER", "AUTO.RTL", "AUTO.LAND", "LOITER", "BRAKE", "POSCTL.ORBIT"})
CIRCLE_CENTRE_NE_M = (0.0, 150.0)
RADIUS_M = 50.0
SPEED_MPS = 5.0
ALTITUDE_M = 30.0


@dataclass(frozen=True, slots=True)
class Cell:
    """A fault cell: the relay's faults, and optionally an outage ``outage_s`` long starting ``outage_after_s``
    of simulation time after the transfer was requested."""

    name: str
    faults: FaultConfig = field(default_factory=FaultConfig)
    outage_after_s: float | None = None
    outage_s: float = 5.0


def _f(**kw: Any) -> FaultConfig:
    return FaultConfig(seed=kw.pop("seed", 1), **kw)


FULL_MATRIX: tuple[Cell, ...] = (
    Cell("clean"),
    Cell("loss 10 %", _f(loss_p=0.10)),
    Cell("loss 30 %", _f(loss_p=0.30)),
    Cell("delay 100 ms + jitter 20 ms", _f(delay_ms=100.0, jitter_ms=20.0)),
    Cell("delay 300 ms + jitter 50 ms", _f(delay_ms=300.0, jitter_ms=50.0)),
    Cell("dup 5 % + reorder 5 %", _f(dup_p=0.05, reorder_p=0.05, jitter_ms=5.0)),
    Cell("corrupt 5 %", _f(corrupt_p=0.05)),
    Cell("loss 10 % + delay 100 ms + jitter 20 ms", _f(loss_p=0.10, delay_ms=100.0, jitter_ms=20.0)),
    Cell("outage 5 s mid-transfer", outage_after_s=8.0),
)
QUICK_MATRIX: tuple[Cell, ...] = (
    Cell("clean"),
    Cell("loss 30 %", _f(loss_p=0.30)),
    Cell("outage 5 s mid-transfer", outage_after_s=8.0),
)


def longest_gap_s(times_s: list[float], t0_s: float, t1_s: float) -> float | None:
    """The longest interval between successive times inside [t0_s, t1_s] (including the window's edges)."""
    inside = [t for t in times_s if t0_s <= t <= t1_s]
    if not inside:
        return None
    edges = [t0_s, *inside, t1_s]
    return max(b - a for a, b in itertools.pairwise(edges))


async def _vehicle_wait(fl: Any, dt_s: float, wall_s: float = 120.0) -> None:
    from companion.service.demo import _until

    t_end = fl.service.now_s() + dt_s
    await _until(lambda: fl.service.now_s() >= t_end, wall_s, f"{dt_s:g} s of vehicle time")


async def fly_cell(cell: Cell, *, log: Callable[[str], None] = lambda text: None) -> dict[str, Any]:
    """Fly ``cell``; returns its row (see the module header for what is measured)."""
    from companion.service import ControlState
    from companion.service.demo import (
        COPTER_AIRFRAME,
        COPTER_LIMITS,
        MAV_CMD_DO_ORBIT,
        MAV_FRAME_LOCAL_NED,
        DemoFailed,
        _until,
        check,
        flight,
        fly_transfer,
        last_error,
        request_orbit,
        takeoff,
        wait_on_circle,
    )

    row: dict[str, Any] = {
        "cell": cell.name,
        "faults": _faults_text(cell),
        "outcome": "failed",
        "completed": False,
        "safely_held": False,
        "radius_error_m": None,
        "longest_setpoint_gap_s": None,
        "failsafe": "none",
        "next_request_ok": False,
        "detail": "",
    }
    moving = COPTER_LIMITS  # (v_min 0: the next request may start from the hover a failsafe left)
    relays: list[Relay] = []
    async with contextlib.AsyncExitStack() as stack:

        async def via(port: int) -> str:
            relay = Relay("udpin:127.0.0.1:0", f"udpout:127.0.0.1:{port}", cell.faults, lockstep=True)
            relay.watch_msgids = frozenset({MSG_SET_POSITION_TARGET_LOCAL_NED})
            await stack.enter_async_context(relay)
            relays.append(relay)
            return f"udpout:127.0.0.1:{relay.local_address('a')[1]}"

        try:
            async with flight(
                flavor="px4",
                vehicle="copter",
                speedup=20.0,
                lockstep=True,
                via=via,
                limits=COPTER_AIRFRAME,
                service_limits=moving,
                default_speed_mps=SPEED_MPS,
            ) as fl:
                relay, core, svc = relays[0], fl.core, fl.service
                await takeoff(fl, ALTITUDE_M)
                await fl.gcs.command_ok(
                    1,
                    MAV_CMD_DO_ORBIT,
                    (-RADIUS_M, SPEED_MPS, 0, 0, 0, 0, -ALTITUDE_M),
                    frame=MAV_FRAME_LOCAL_NED,
                    x=0,
                    y=0,
                    peers=fl.sim,
                )
                await _vehicle_wait(fl, 20.0)  # PX4's own orbit flies at the speed it can (3 m/s here)
                v = fl.tm.velocity_ned_mps
                await wait_on_circle(fl, (0.0, 0.0), RADIUS_M, max(1.0, math.hypot(v[0], v[1])), tol_m=3.0)
                log(f"{cell.name}: on the first circle at t {svc.now_s():.0f} s; requesting the transfer")
                t_req = svc.now_s()
                if cell.outage_after_s is not None:
                    relay.add_outage(relay.now_s + cell.outage_after_s, cell.outage_s)
                plans_before = core.plan_index
                result = await request_orbit(fl, CIRCLE_CENTRE_NE_M, RADIUS_M, speed_mps=SPEED_MPS)
                if result != 0:
                    row["detail"] = f"request refused (MAV_RESULT {result}): {core.last_refusal}"
                try:
                    m = await fly_transfer(fl, laps=1.0, radius_m=RADIUS_M, plans_before=plans_before)
                    err = m.get("arrival_radius_error_m")
                    row["radius_error_m"] = err
                    row["length_error_pct"] = m.get("length_error_pct")
                    # on the target circle after one lap (the flown-length mark of the thesis plane's demo is not
                    # a link property: the copter's lag shortens it in the clean cell too, see the table)
                    row["completed"] = err is not None and err < 10.0 and bool(m.get("lap_completed"))
                    row["detail"] = "" if row["completed"] else (check(m) or "")
                except DemoFailed as exc:
                    row["detail"] = str(exc)
                t_end = svc.now_s()
                times = relay.delivered_times.get(("a_to_b", MSG_SET_POSITION_TARGET_LOCAL_NED), [])
                t0 = core.active_plan_start_s if core.active_plan_start_s is not None else t_req
                row["longest_setpoint_gap_s"] = longest_gap_s(times, max(t0, t_req), t_end)
                row["failsafe"] = _failsafe(svc, core)
                if not row["completed"]:
                    await _vehicle_wait(fl, 3.0)  # let the autopilot's own failsafe act and say so
                    mode = fl.tm.mode
                    row["vehicle_mode"] = mode
                    row["safely_held"] = (
                        core.state is ControlState.IDLE and mode in HOLD_MODES and -fl.tm.position_ned_m[2] > 5.0
                    )
                # the next request, once the link is back: onto the circle about home
                with contextlib.suppress(DemoFailed):
                    await _until(
                        lambda: (
                            core.vehicle.position_age_s(svc.now_s()) < 0.25
                            and core.vehicle.heartbeat_age_s(svc.now_s()) < 1.5
                        ),
                        60.0,
                        "the link back",
                    )
                await _vehicle_wait(fl, 2.0)
                plans_before = core.plan_index
                result = await request_orbit(fl, (0.0, 0.0), RADIUS_M, direction="either", speed_mps=SPEED_MPS)
                if result == 0:
                    with contextlib.suppress(DemoFailed):
                        await _until(
                            lambda: core.plan_index > plans_before and core.state is ControlState.ACTIVE,
                            120.0,
                            "control again",
                        )
                    row["next_request_ok"] = core.state is ControlState.ACTIVE and core.plan_index > plans_before
                if not row["next_request_ok"]:
                    row["detail"] += f"; next request: MAV_RESULT {result}, {last_error(svc)}"
                row["errors_logged"] = sum(1 for e in svc.events if e.level == "error")
                row["relay"] = {lane: _lane_counts(getattr(relay.stats, lane)) for lane in ("a_to_b", "b_to_a")}
                row["vehicle_s_per_wall_s"] = None
        except (CompanionError, OSError) as exc:
            row["detail"] = f"{type(exc).__name__}: {exc}"
    row["outcome"] = "completed" if row["completed"] else ("safely held" if row["safely_held"] else "failed")
    return row


def _failsafe(svc: Any, core: Any) -> str:
    said = [
        e.text
        for e in svc.events
        if (e.kind == "failsafe" or (e.kind == "link" and "stale" in e.text)) and e.level in ("warn", "error")
    ]
    if said:
        return said[-1]
    if core.stats.link_losses:
        return f"{core.stats.link_losses} link loss(es)"
    return "none"


def _lane_counts(stats: Any) -> dict[str, int]:
    keys = ("received", "dropped_loss", "dropped_outage", "corrupted", "duplicated", "reordered", "delivered")
    return {k: int(getattr(stats, k)) for k in keys}


def _faults_text(cell: Cell) -> str:
    f = cell.faults
    parts = [
        f"loss {f.loss_p:g}" if f.loss_p else "",
        f"delay {f.delay_ms:g} ms" if f.delay_ms else "",
        f"jitter {f.jitter_ms:g} ms" if f.jitter_ms else "",
        f"dup {f.dup_p:g}" if f.dup_p else "",
        f"reorder {f.reorder_p:g}" if f.reorder_p else "",
        f"corrupt {f.corrupt_p:g}" if f.corrupt_p else "",
        f"outage {cell.outage_s:g} s at +{cell.outage_after_s:g} s" if cell.outage_after_s is not None else "",
    ]
    return ", ".join(p for p in parts if p) or "none"


def _finite(x: Any) -> bool:
    return isinstance(x, float) and math.isfinite(x)
