"""A synthetic flight fed through the recorder's public API: for tests, the viewer check and the docs.

The vehicle flies north along ``east = 0`` at 25 m/s for 2000 m, then joins (tangentially, turning right =
``cw``) the target circle centred at (2000, 800) m with radius 800 m, and flies part of a lap. Three plans
(initial, then two replans re-planned from where the vehicle is), setpoints at ``setpoint_rate_hz``, vehicle
samples at ``vehicle_rate_hz``, events including one failsafe, during which the setpoint stream pauses for 1.2 s (a new session after it).
Local NED, altitude 100 m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from companion.dynamics import DEFAULT_THESIS_LIMITS
from companion.planner import Plan, PlanSamples
from companion.recording._recorder import FlightRecorder, NullRecorder

__all__ = ["SyntheticFlight", "fly_synthetic"]

SPEED_MPS = 25.0
STRAIGHT_M = 2000.0
CENTRE_NE_M = (2000.0, 800.0)
RADIUS_M = 800.0
ALTITUDE_M = 100.0
#: setpoints stop over this vehicle-time window (a failsafe), then stream again in a new session
PAUSE_S = (100.0, 101.2)


@dataclass(frozen=True, slots=True)
class SyntheticFlight:
    """What was fed to the recorder (for tests to compare against)."""

    setpoint_t_s: np.ndarray
    vehicle_t_s: np.ndarray
    vehicle_pos_ned_m: np.ndarray
    plan_starts_s: tuple[float, ...]
    plan_reasons: tuple[str, ...]
    events: tuple[tuple[float, str, str, str], ...]
    summary: dict[str, Any]


def _reference(t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity and acceleration (NED) of the reference path at times ``t_s``."""
    t_turn = STRAIGHT_M / SPEED_MPS
    pos = np.zeros((len(t_s), 3))
    vel = np.zeros((len(t_s), 3))
    acc = np.zeros((len(t_s), 3))
    pos[:, 2] = -ALTITUDE_M
    straight = t_s < t_turn
    pos[straight, 0] = SPEED_MPS * t_s[straight]
    vel[straight, 0] = SPEED_MPS
    # on the circle: starts at its west point heading north, cw (right turn) about the centre
    omega = SPEED_MPS / RADIUS_M
    # phi: angle of (pos - centre) from north towards east; cw seen from above increases it
    phi = -math.pi / 2 + omega * (t_s[~straight] - t_turn)
    pos[~straight, 0] = CENTRE_NE_M[0] + RADIUS_M * np.cos(phi)
    pos[~straight, 1] = CENTRE_NE_M[1] + RADIUS_M * np.sin(phi)
    vel[~straight, 0] = -RADIUS_M * omega * np.sin(phi)
    vel[~straight, 1] = RADIUS_M * omega * np.cos(phi)
    acc[~straight, 0] = -RADIUS_M * omega**2 * np.cos(phi)
    acc[~straight, 1] = -RADIUS_M * omega**2 * np.sin(phi)
    return pos, vel, acc


def _plan(index: int, t_start_s: float, solve_ms: float) -> Plan:
    t_arrive = STRAIGHT_M / SPEED_MPS
    rel = np.linspace(0.0, t_arrive - t_start_s, 41)
    pos, vel, acc = _reference(t_start_s + rel)
    acc[-1] = (0.0, SPEED_MPS**2 / RADIUS_M, 0.0)  # centripetal, keeps it on the circle (turning right)
    samples = PlanSamples(
        t_s=rel,
        north_m=pos[:, 0],
        east_m=pos[:, 1],
        v_north_mps=vel[:, 0],
        v_east_mps=vel[:, 1],
        a_north_mps2=acc[:, 0],
        a_east_mps2=acc[:, 1],
    )
    length = STRAIGHT_M - SPEED_MPS * t_start_s
    return Plan(
        id=f"synthetic-{index}",
        status="optimal",
        cost_kind="distance",
        cost=length,
        length_m=length,
        duration_s=float(rel[-1]),
        lower_bound_m=length * 0.999,
        gap=0.001,
        arrival_direction="cw",
        solve_time_ms=solve_ms,
        samples=samples,
    )


def fly_synthetic(
    rec: FlightRecorder | NullRecorder,
    *,
    duration_s: float = 140.0,
    setpoint_rate_hz: float = 20.0,
    vehicle_rate_hz: float = 10.0,
    tracking_offset_m: float = 0.5,
) -> SyntheticFlight:
    """Feed a synthetic flight into ``rec`` (does not close it) and return what was fed."""
    from companion.recording._summary import FlightArrays, PlanRecord, summary_from_arrays

    rec.log_limits(DEFAULT_THESIS_LIMITS)
    rec.log_circle(t_vehicle_s=0.0, name="initial", centre_ne_m=(0.0, -700.0), radius_m=700.0, direction="cw")
    rec.log_circle(t_vehicle_s=0.0, name="target", centre_ne_m=CENTRE_NE_M, radius_m=RADIUS_M, direction="cw")
    events: list[tuple[float, str, str, str]] = [(0.0, "info", "mode", "OFFBOARD")]
    rec.log_event(t_vehicle_s=0.0, level="info", kind="mode", text="OFFBOARD")
    plan_starts = (0.0, 30.0, 60.0)
    reasons = ("initial", "drift", "periodic")
    plans = [_plan(i, t, 100.0 + 40.0 * i) for i, t in enumerate(plan_starts)]
    sp_t = np.arange(0.0, duration_s, 1.0 / setpoint_rate_hz)
    v_t = np.arange(0.0, duration_s, 1.0 / vehicle_rate_hz)
    sp_pos, sp_vel, sp_acc = _reference(sp_t)
    v_pos, v_vel, _ = _reference(v_t)
    # the vehicle flies a little to the right of the setpoint (0.5 m)
    heading = np.arctan2(v_vel[:, 1], v_vel[:, 0])
    v_pos[:, 0] += -tracking_offset_m * np.sin(heading)
    v_pos[:, 1] += tracking_offset_m * np.cos(heading)
    next_plan = 0
    j = 0
    sent: list[int] = []
    for i, t in enumerate(sp_t):
        while next_plan < len(plans) and plan_starts[next_plan] <= t:
            rec.log_plan(
                t_vehicle_s=float(t),
                plan=plans[next_plan],
                plan_index=next_plan,
                t_start_vehicle_s=plan_starts[next_plan],
                reason=reasons[next_plan],
                altitude_m=ALTITUDE_M,
            )
            events.append((float(t), "info", "replan", f"plan {next_plan}: {reasons[next_plan]}"))
            rec.log_event(t_vehicle_s=float(t), level="info", kind="replan", text=events[-1][3])
            next_plan += 1
        while j < len(v_t) and v_t[j] <= t:
            rec.log_vehicle(
                t_vehicle_s=float(v_t[j]),
                position_ned_m=tuple(v_pos[j]),
                velocity_ned_mps=tuple(v_vel[j]),
                mode="OFFBOARD",
                armed=True,
            )
            if j % int(vehicle_rate_hz) == 0:
                rec.log_target(t_vehicle_s=float(v_t[j]), north_m=2600.0, east_m=800.0, v_north_mps=0.0, v_east_mps=0.0)
            j += 1
        if PAUSE_S[0] <= t < PAUSE_S[1]:
            continue  # the stream paused (failsafe); a new session starts after it
        rec.log_setpoint(
            t_vehicle_s=float(t),
            position_ned_m=tuple(sp_pos[i]),
            velocity_ned_mps=tuple(sp_vel[i]),
            accel_ned_mps2=tuple(sp_acc[i]),
            session=0 if t < PAUSE_S[0] else 1,
        )
        sent.append(i)
        if i == int(PAUSE_S[0] * setpoint_rate_hz) - 1:
            events.append((float(t), "warn", "failsafe", "link loss 1.2 s: stream paused (synthetic)"))
            rec.log_event(t_vehicle_s=float(t), level="warn", kind="failsafe", text=events[-1][3])
    events.append((float(sp_t[-1]), "info", "done", "synthetic flight over"))
    rec.log_event(t_vehicle_s=float(sp_t[-1]), level="info", kind="done", text=events[-1][3])
    arrays = FlightArrays(
        vehicle_t_s=v_t,
        vehicle_pos_ned_m=v_pos,
        vehicle_vel_ned_mps=v_vel,
        setpoint_t_s=sp_t[sent],
        setpoint_pos_ned_m=sp_pos[sent],
        setpoint_session=(sp_t[sent] >= PAUSE_S[0]).astype(int),
        plans=tuple(
            PlanRecord(
                index=i,
                t_vehicle_s=plan_starts[i],
                t_start_vehicle_s=plan_starts[i],
                reason=reasons[i],
                status=p.status,
                length_m=float(p.length_m or math.nan),
                duration_s=float(p.duration_s or math.nan),
                gap=float(p.gap or math.nan),
                solve_time_ms=p.solve_time_ms,
                north_m=p.samples.north_m if p.samples else np.empty(0),
                east_m=p.samples.east_m if p.samples else np.empty(0),
            )
            for i, p in enumerate(plans)
        ),
        target_centre_ne_m=CENTRE_NE_M,
        target_radius_m=RADIUS_M,
        event_kinds=tuple(e[2] for e in events),
        event_levels=tuple(e[1].upper() for e in events),
    )
    summary = summary_from_arrays(arrays)
    rec.log_summary(summary)
    return SyntheticFlight(
        setpoint_t_s=sp_t[sent],
        vehicle_t_s=v_t,
        vehicle_pos_ned_m=v_pos,
        plan_starts_s=plan_starts,
        plan_reasons=reasons,
        events=tuple(events),
        summary=summary,
    )
