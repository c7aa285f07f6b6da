"""The comparison of Chapter 4 as data: cases, the receding-horizon grid, table rows, run-time percentiles.

Pure: plans in, dicts out; the ``companion compare`` shell runs the planners, times them and writes files.
Efficiency is computed as the thesis does (Tables 4.1-4.3): ``efficiency vs X = (X - shooting) / X * 100``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from companion.baselines import thesis
from companion.baselines._dubins_thesis import initial_circle_of
from companion.baselines._receding_horizon import RecedingHorizonRun
from companion.dynamics import DEFAULT_THESIS_LIMITS
from companion.planner import Plan, Scenario, StartState, TargetCircle

#: Steps dt (s) and steps per horizon N (T = N dt) of the full sweep: covers every (T, dt) of Table 4.3.
FULL_STEPS_S: tuple[float, ...] = (1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0)
FULL_N: tuple[int, ...] = (1, 2, 3, 4, 5, 6, 7, 8)
QUICK_STEPS_S: tuple[float, ...] = (2.0, 3.5)
QUICK_N: tuple[int, ...] = (2, 4, 7)


@dataclass(frozen=True, slots=True)
class Case:
    """One scenario of the comparison; ``exit_angle_deg`` is set for the thesis' own scenarios."""

    id: str
    scenario: Scenario
    initial_circle: TargetCircle
    exit_angle_deg: int | None = None


def rh_grid(*, quick: bool) -> list[tuple[float, float]]:
    """``(T, dt)`` pairs of the receding-horizon sweep, in seconds."""
    steps, ns = (QUICK_STEPS_S, QUICK_N) if quick else (FULL_STEPS_S, FULL_N)
    return [(n * dt, dt) for dt in steps for n in ns]


def thesis_cases(angles_deg: tuple[int, ...] = thesis.EXIT_ANGLES_DEG) -> list[Case]:
    return [Case(f"thesis{a:+d}", thesis.thesis_scenario(a), thesis.INITIAL_CIRCLE, a) for a in angles_deg]


def random_cases(n: int, seed: int) -> list[Case]:
    """``n`` random transfers for the thesis' vehicle: start on a min-radius circle (random sense), target circle
    at 1.7-4.5 km in a random direction, radius 500-1000 m, arrival ``cw``/``ccw``/``either`` at random; the two
    circles never overlap (so the thesis-style tangent lines exist)."""
    rng = np.random.default_rng(seed)
    lim = DEFAULT_THESIS_LIMITS
    out = []
    for i in range(n):
        heading = float(rng.uniform(0.0, 2.0 * math.pi))
        v = lim.v_min_mps
        start = StartState(north_m=0.0, east_m=0.0, v_north_mps=v * math.cos(heading), v_east_mps=v * math.sin(heading))
        radius = float(rng.uniform(500.0, 1000.0))
        dist = float(rng.uniform(2.0 * lim.turn_radius_m + radius + 200.0, 4500.0))
        bearing = float(rng.uniform(0.0, 2.0 * math.pi))
        direction = str(rng.choice(["cw", "ccw", "either"]))
        circle = TargetCircle(
            north_m=dist * math.cos(bearing),
            east_m=dist * math.sin(bearing),
            radius_m=radius,
            direction=direction,  # type: ignore[arg-type]
        )
        scenario = Scenario(start=start, circle=circle, limits=lim, cost="distance", id=f"random{i}")
        init = initial_circle_of(scenario, "ccw" if rng.uniform() < 0.5 else "cw")
        # move the whole problem so the initial circle's centre is the origin (figures read better)
        shift = init.centre_ne
        start = StartState(
            north_m=-shift[0], east_m=-shift[1], v_north_mps=start.v_north_mps, v_east_mps=start.v_east_mps
        )
        circle = TargetCircle(
            north_m=circle.north_m - shift[0],
            east_m=circle.east_m - shift[1],
            radius_m=radius,
            direction=circle.direction,
        )
        scenario = Scenario(start=start, circle=circle, limits=lim, cost="distance", id=f"random{i}")
        init = TargetCircle(north_m=0.0, east_m=0.0, radius_m=init.radius_m, direction=init.direction)
        out.append(Case(f"random{i}", scenario, init))
    return out


def efficiency_pct(other_m: float | None, shooting_m: float | None) -> float | None:
    """The thesis' efficiency of the shooting planner against another's cost: ``(X - shooting) / X * 100``."""
    if (
        other_m is None
        or shooting_m is None
        or not (math.isfinite(other_m) and math.isfinite(shooting_m))
        or other_m <= 0
    ):
        return None
    return (other_m - shooting_m) / other_m * 100.0


def _len(plan: Plan | None) -> float | None:
    if plan is None or plan.length_m is None or not math.isfinite(plan.length_m):
        return None
    return float(plan.length_m)


def table_row(
    case: Case,
    *,
    shooting: Plan | None,
    dubins_thesis: Plan,
    dubins_forward: Plan,
    dubins: Plan,
    rh_best: RecedingHorizonRun | None,
    rh_at_thesis: RecedingHorizonRun | None,
    rh_runs: Sequence[RecedingHorizonRun] = (),
) -> dict[str, object]:
    """One row of the comparison table (lengths in m, efficiencies and gaps in %; ``None`` = not available)."""
    a = case.exit_angle_deg
    ours = _len(shooting) if shooting is not None and shooting.ok else None
    lower = _len(dubins)
    rh = rh_best.length_m if rh_best is not None and rh_best.plan.ok else None
    arrived = [r.length_m for r in rh_runs if r.plan.ok]
    t_shoot = thesis.TABLE_4_1_SHOOTING_M.get(a) if a is not None else None
    t_dub = thesis.TABLE_4_1_DUBINS_M.get(a) if a is not None else None
    t_rh = float(thesis.TABLE_4_3_RH_MIN_M[a]) if a is not None else None
    t_rh_tdt = thesis.TABLE_4_3_RH_BEST_T_DT_S.get(a) if a is not None else None
    row: dict[str, object] = {
        "case": case.id,
        "exit_angle_deg": a,
        "thesis_shooting_m": t_shoot,
        "ours_m": ours,
        "ours_status": shooting.status if shooting is not None else "not run",
        "lower_bound_m": lower,
        "our_gap_pct": None if ours is None or lower is None else (ours - lower) / lower * 100.0,
        "ours_vs_thesis_pct": None if ours is None or t_shoot is None else (ours - t_shoot) / t_shoot * 100.0,
        "thesis_dubins_m": t_dub,
        "dubins_thesis_m": _len(dubins_thesis),
        "dubins_thesis_flyable": dubins_thesis.ok,
        "dubins_forward_m": _len(dubins_forward),
        "true_dubins_m": lower,
        "rh_m": rh,
        "rh_T_s": rh_best.horizon_s if rh_best is not None else None,
        "rh_dt_s": rh_best.step_s if rh_best is not None else None,
        "rh_at_thesis_T_dt_m": rh_at_thesis.length_m if rh_at_thesis is not None and rh_at_thesis.plan.ok else None,
        "thesis_rh_min_m": t_rh,
        "rh_average_m": float(np.mean(arrived)) if arrived else None,
        "rh_not_arrived": len(rh_runs) - len(arrived),
        "thesis_rh_average_m": thesis.TABLE_4_2_RH_AVERAGE_M.get(a) if a is not None else None,
        "thesis_rh_T_s": t_rh_tdt[0] if t_rh_tdt else None,
        "thesis_rh_dt_s": t_rh_tdt[1] if t_rh_tdt else None,
        "eff_vs_dubins_thesis_pct": efficiency_pct(_len(dubins_thesis), ours),
        "thesis_eff_vs_dubins_pct": efficiency_pct(t_dub, t_shoot),
        "eff_vs_true_dubins_pct": efficiency_pct(lower, ours),
        "eff_vs_rh_pct": efficiency_pct(rh, ours),
        "thesis_eff_vs_rh_pct": efficiency_pct(t_rh, t_shoot),
        "rh_not_better_than_ours": None if ours is None or rh is None else bool(rh >= ours),
    }
    return row


def percentiles_ms(times_ms: list[float]) -> dict[str, float]:
    """``n``, ``p50``, ``p95``, ``max`` of a list of run times (ms)."""
    if not times_ms:
        return {"n": 0, "p50": math.nan, "p95": math.nan, "max": math.nan}
    t = np.asarray(times_ms, dtype=float)
    return {
        "n": int(t.size),
        "p50": float(np.percentile(t, 50)),
        "p95": float(np.percentile(t, 95)),
        "max": float(t.max()),
    }
