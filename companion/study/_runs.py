"""A study's unit of work and its rows: one paired run in, two CSV fragments out (pure, picklable).

``runs.csv`` has one row per run with both methods' indices, plan counts and switching branch counts. Every
number in it is a deterministic function of (seed, run index, configuration), formatted with fixed precision,
so the file is byte-identical whatever executed the runs. Solve times are wall-clock, never reproducible to
the byte, so they go to ``solve_times.csv`` beside it: one row per plan (run, method, update, cost kind,
status, solve ms), which is what the solve-time percentiles per cost are computed from: one row per plan
solved (a switching plan taken from the distance mission, :func:`~companion.study._mission.run_pair`, has none).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from typing import Any

from companion.study._field import UrbanField
from companion.study._mission import METHODS, MissionConfig, MissionResult, run_pair

__all__ = ["RUN_COLUMNS", "TIMING_COLUMNS", "config_fingerprint", "run_job"]

KINDS: tuple[str, ...] = ("time", "distance", "speed")
_PER_METHOD = ("rho_uav", "rho_target", "plans", "failed", *(f"n_{k}" for k in KINDS), "circle_err_m")
RUN_COLUMNS: tuple[str, ...] = ("run", *(f"{m}_{c}" for m in METHODS for c in _PER_METHOD))
TIMING_COLUMNS: tuple[str, ...] = ("run", "method", "update", "cost_kind", "status", "solve_ms")


def _method_cells(r: MissionResult) -> list[str]:
    return [
        f"{r.rho_uav:.4f}",
        f"{r.rho_target:.4f}",
        str(r.n_plans),
        str(r.n_failed),
        *(str(r.cost_kinds.count(k)) for k in KINDS),
        f"{r.mean_circle_error_m:.3f}",
    ]


def run_job(config: MissionConfig, seed: int, run_index: int, fld: UrbanField | None) -> tuple[int, str, str]:
    """Fly run ``run_index`` with both methods; return ``(run_index, runs.csv row, solve_times.csv rows)``.

    Module-level and returning strings only, so that it pickles to a process pool or a Dask worker and the
    parent holds no paths.
    """
    pair = run_pair(config, seed, run_index, fld=fld)
    row = ",".join([str(run_index), *(c for m in METHODS for c in _method_cells(pair.results[m]))]) + "\n"
    timing = "".join(
        f"{run_index},{m},{k},{kind},{status},{ms:.2f}\n"
        for m in METHODS
        for k, (kind, status, ms, reused) in enumerate(
            zip(
                pair.results[m].cost_kinds,
                pair.results[m].statuses,
                pair.results[m].solve_ms,
                pair.results[m].reused,
                strict=True,
            )
        )
        if not reused  # the other method's plan of the same scenario: its solve is already counted
    )
    return run_index, row, timing


def config_fingerprint(config: MissionConfig, seed: int, field_sha256: str | None) -> dict[str, Any]:
    """What a resumed study must match: the seed, every parameter and the GeoJSON file's hash."""
    params = json.loads(json.dumps(dataclasses.asdict(config), default=str))
    digest = hashlib.sha256(json.dumps(params, sort_keys=True).encode()).hexdigest()
    return {"seed": seed, "config_sha256": digest, "geojson_sha256": field_sha256, "config": params}
