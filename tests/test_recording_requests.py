"""A recording holding two requests is summarised per request (issue 10 row 11: a two-request recording was
summarised from the last plan and circle only, "arrival radius error 135 m", the second request counted as a
replan, "lap completed False").

The flight, by construction (10 m/s throughout, NED): north from (0, 0) for 20 s; a cw circle A of 100 m
(centre 100 m to the right) for 80 s (1.27 laps); request 2 at t = 100 s: straight ahead for 20 s; a cw circle
B of 100 m for 80 s. Each request's numbers are known: planned 200 m, radius error 0, one lap (62.8 s) done.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from companion.planner import Plan, PlanSamples
from companion.recording import FlightRecorder, read_recording
from companion.recording._summary import summary_from_recording

V, R, DT = 10.0, 100.0, 0.05
#: (start s, curvature 1/m) of each piece: straight, circle A, straight, circle B
PIECES = ((0.0, 0.0), (20.0, 1.0 / R), (100.0, 0.0), (120.0, 1.0 / R))
T_END = 200.0


def _reference() -> tuple[np.ndarray, np.ndarray, np.ndarray, list[tuple[float, float]]]:
    """Times, positions (n, 2), velocities (n, 2) and the centre of each circle piece."""
    t = np.arange(0.0, T_END + DT / 2, DT)
    k = np.zeros_like(t)
    for start, kappa in PIECES:
        k[t >= start - 1e-9] = kappa
    psi = np.concatenate([[0.0], np.cumsum(V * k[:-1] * DT)])  # heading from north towards east (cw +)
    # exact integration of a constant-curvature step (chord of the arc) to keep the circles exact
    p = np.zeros((t.size, 2))
    for i in range(1, t.size):
        kk, dpsi = k[i - 1], V * k[i - 1] * DT
        if kk == 0.0:
            step = V * DT * np.array([math.cos(psi[i - 1]), math.sin(psi[i - 1])])
        else:
            chord = 2.0 / kk * math.sin(dpsi / 2)
            step = chord * np.array([math.cos(psi[i - 1] + dpsi / 2), math.sin(psi[i - 1] + dpsi / 2)])
        p[i] = p[i - 1] + step
    v = V * np.column_stack([np.cos(psi), np.sin(psi)])
    centres = []
    for start, kappa in PIECES:
        if kappa:
            i = round(start / DT)
            right = np.array([-math.sin(psi[i]), math.cos(psi[i])])
            c = p[i] + R * right
            centres.append((float(c[0]), float(c[1])))
    return t, p, v, centres


def _plan(i: int, t: np.ndarray, p: np.ndarray, v: np.ndarray, t0: float) -> Plan:
    sel = (t >= t0 - 1e-9) & (t <= t0 + 20.0 + 1e-9)
    rel = t[sel] - t0
    samples = PlanSamples(
        t_s=rel,
        north_m=p[sel, 0],
        east_m=p[sel, 1],
        v_north_mps=v[sel, 0],
        v_east_mps=v[sel, 1],
        a_north_mps2=np.zeros(rel.size),
        a_east_mps2=np.zeros(rel.size),
    )
    return Plan(
        id=f"req-{i}",
        status="optimal",
        cost_kind="distance",
        cost=200.0,
        length_m=200.0,
        duration_s=float(rel[-1]),
        lower_bound_m=200.0,
        gap=0.0,
        arrival_direction="cw",
        solve_time_ms=5.0,
        samples=samples,
    )


@pytest.fixture(scope="module")
def two_requests(tmp_path_factory: pytest.TempPathFactory) -> dict:  # type: ignore[type-arg]
    t, p, v, centres = _reference()
    path: Path = tmp_path_factory.mktemp("req") / "two.rrd"
    rec = FlightRecorder(path)
    for i, (t0, centre) in enumerate(zip((0.0, 100.0), centres, strict=True)):
        j0 = round(t0 / DT)
        for j in range(j0, t.size if i == 1 else round(100.0 / DT)):
            if j == j0:
                rec.log_circle(t_vehicle_s=t0, name="target", centre_ne_m=centre, radius_m=R, direction="cw")
                rec.log_plan(
                    t_vehicle_s=t0,
                    plan=_plan(i, t, p, v, t0),
                    plan_index=i + 1,
                    t_start_vehicle_s=t0,
                    reason="request",
                    altitude_m=50.0,
                )
                rec.log_circle(t_vehicle_s=t0, name="target", centre_ne_m=centre, radius_m=R, direction="cw")
            pos = (float(p[j, 0]), float(p[j, 1]), -50.0)
            vel = (float(v[j, 0]), float(v[j, 1]), 0.0)
            rec.log_vehicle(
                t_vehicle_s=float(t[j]), position_ned_m=pos, velocity_ned_mps=vel, mode="OFFBOARD", armed=True
            )
            rec.log_setpoint(
                t_vehicle_s=float(t[j]),
                position_ned_m=pos,
                velocity_ned_mps=vel,
                accel_ned_mps2=(0.0, 0.0, 0.0),
                session=1,
            )
    rec.close(timeout_s=90.0)  # (generous: the recorder thread competes with the whole machine)
    assert rec.status.startswith("stopped: closed"), rec.status
    assert rec.dropped == 0 and rec.item_errors == 0
    return {"summary": summary_from_recording(read_recording(path)), "centres": centres}


def test_each_request_has_its_own_plan_circle_and_lap(two_requests: dict) -> None:  # type: ignore[type-arg]
    s, centres = two_requests["summary"], two_requests["centres"]
    assert s["plans"] == 2 and s["replans"] == 0  # the second request is a new transfer, not a replan
    reqs = s["requests"]
    assert [r["request"] for r in reqs] == [1, 2]
    for r, centre, t0 in zip(reqs, centres, (0.0, 100.0), strict=True):
        assert r["circle_centre_ne_m"] == pytest.approx(list(centre), abs=1e-6)
        assert r["circle_radius_m"] == R
        assert r["transfer_start_s"] == pytest.approx(t0)
        assert r["planned_length_m"] == pytest.approx(200.0)
        assert r["flown_length_m"] == pytest.approx(200.0, rel=0.01)
        assert r["arrival_radius_error_m"] == pytest.approx(0.0, abs=0.05)
        assert r["radius_error_max_m"] < 0.1
        assert r["lap_s"] == pytest.approx(2 * math.pi * R / V, rel=0.01)
        assert r["lap_completed"] is True
        assert r["cross_track_m"]["max"] < 0.05
        assert r["replans"] == 0
    # the top level is the last request's, as the demo prints it
    assert s["arrival_radius_error_m"] == pytest.approx(reqs[1]["arrival_radius_error_m"])
    assert s["lap_completed"] is True
