"""Paths made of constant-curvature pieces, flown at constant speed, and their conversion to a :class:`Plan`.

Frame: local NED, horizontal; positions ``(north_m, east_m)``; heading ``psi`` in radians from north towards
east; signed curvature positive = right turn = clockwise seen from above (the convention of
:func:`companion.dynamics.curvature_per_m`). Senses: ``+1`` = cw, ``-1`` = ccw.

Pure: numpy in, numbers out; no I/O, no clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from companion.errors import ScenarioError
from companion.planner import Direction, Plan, PlanSamples, Scenario, Status

FloatArray = NDArray[np.float64]
TWO_PI = 2.0 * math.pi

SENSE: dict[str, int] = {"cw": 1, "ccw": -1}


@dataclass(frozen=True, slots=True)
class Piece:
    """A constant-curvature piece: signed curvature (1/m, > 0 turns right = cw) and length (m)."""

    curvature_per_m: float
    length_m: float


@dataclass(frozen=True, slots=True)
class PiecewisePath:
    """A start pose (local NED, heading from north towards east) followed by constant-curvature pieces."""

    start_ne: tuple[float, float]
    start_heading_rad: float
    pieces: tuple[Piece, ...]

    @property
    def length_m(self) -> float:
        return float(sum(p.length_m for p in self.pieces))

    def sample(self, s_m: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Pose at arclengths ``s_m`` (clipped to ``[0, length]``): ``pos_ne (k, 2)``, ``heading (k,)``, ``curvature (k,)``.

        At a joint the sample belongs to the piece that starts there (so the curvature is the one flown next).
        """
        s = np.clip(np.atleast_1d(np.asarray(s_m, dtype=float)), 0.0, self.length_m)
        pos = np.empty((s.size, 2))
        heading = np.empty(s.size)
        kappa = np.zeros(s.size)
        p0 = np.array(self.start_ne, dtype=float)
        psi0 = float(self.start_heading_rad)
        s0 = 0.0
        assigned = np.zeros(s.size, dtype=bool)
        n = len(self.pieces)
        for i, piece in enumerate(self.pieces):
            last = i == n - 1
            mask = ~assigned & ((s < s0 + piece.length_m) | last)
            p, psi = advance(p0, psi0, piece.curvature_per_m, s[mask] - s0)
            pos[mask] = p
            heading[mask] = psi
            kappa[mask] = piece.curvature_per_m
            assigned |= mask
            p_end, psi_end = advance(p0, psi0, piece.curvature_per_m, np.array([piece.length_m]))
            p0, psi0 = p_end[0], float(psi_end[0])
            s0 += piece.length_m
        if n == 0:
            pos[:] = p0
            heading[:] = psi0
        return pos, np.mod(heading, TWO_PI), kappa

    def end_pose(self) -> tuple[FloatArray, float]:
        pos, heading, _ = self.sample([self.length_m])
        return pos[0], float(heading[0])


def advance(
    p_ne: ArrayLike, psi_rad: ArrayLike, curvature_per_m: ArrayLike, ds_m: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Pose after flying ``ds_m`` at constant signed curvature from ``(p_ne, psi_rad)``; all arguments broadcast.

    ``p_ne`` has a trailing axis of 2 (north, east). Exact arc (or straight line where the curvature is 0).
    """
    p = np.asarray(p_ne, dtype=float)
    psi = np.asarray(psi_rad, dtype=float)
    k = np.asarray(curvature_per_m, dtype=float)
    ds = np.asarray(ds_m, dtype=float)
    psi1 = psi + k * ds
    straight = np.abs(k) < 1e-12
    k_safe = np.where(straight, 1.0, k)
    dn = np.where(straight, ds * np.cos(psi), (np.sin(psi1) - np.sin(psi)) / k_safe)
    de = np.where(straight, ds * np.sin(psi), (np.cos(psi) - np.cos(psi1)) / k_safe)
    return p + np.stack([dn, de], axis=-1), psi1


def heading_of(v_ne: ArrayLike) -> float:
    v = np.asarray(v_ne, dtype=float)
    return float(math.atan2(v[1], v[0]))


def forward_angle(u_from: FloatArray, u_to: FloatArray, sense: int) -> FloatArray:
    """Angle (rad, in ``[0, 2 pi)``) swept going from unit radial ``u_from`` to ``u_to`` round a circle in ``sense``."""
    cross = u_from[..., 0] * u_to[..., 1] - u_from[..., 1] * u_to[..., 0]
    dot = u_from[..., 0] * u_to[..., 0] + u_from[..., 1] * u_to[..., 1]
    a = np.mod(sense * np.arctan2(cross, dot), TWO_PI)
    return np.where(a > TWO_PI - 1e-9, 0.0, a)


def perp(u: FloatArray) -> FloatArray:
    """``u`` turned 90 deg clockwise seen from above (NED): the direction of cw motion at radial ``u``."""
    return np.stack([-u[..., 1], u[..., 0]], axis=-1)


def check_baseline_scenario(scenario: Scenario) -> None:
    """The baselines fly at constant ``v_min``: they need a vehicle that cannot hover and a positive radius."""
    if scenario.limits.v_min_mps <= 0.0:
        raise ScenarioError(
            "limits.v_min_mps",
            f"the baselines fly at constant v_min and need v_min > 0, got {scenario.limits.v_min_mps}",
        )
    if not scenario.circle.radius_m > 0.0:
        raise ScenarioError("circle.radius_m", f"must be > 0, got {scenario.circle.radius_m}")
    if scenario.start.speed_mps <= 0.0:
        raise ScenarioError("start", "the start velocity must be non-zero (it gives the heading)")


def directions_of(scenario: Scenario) -> tuple[Direction, ...]:
    d = scenario.circle.direction
    return ("cw", "ccw") if d == "either" else (d,)  # type: ignore[return-value]


def plan_from_path(
    scenario: Scenario,
    path: PiecewisePath | tuple[PiecewisePath, ...],
    *,
    planner: str,
    arrival_direction: Direction,
    status: Status = "feasible",
    message: str = "",
    lower_bound_m: float | None = None,
    sample_dt_s: float = 1.0,
    speed_mps: float | None = None,
) -> Plan:
    """Sample ``path`` flown at ``speed_mps`` (default ``v_min``) into a :class:`Plan` (local NED).

    The samples lie exactly on the geometric path, evenly spaced in time (the step is ``duration / ceil(duration
    / sample_dt_s)``); ``a_k = (v_{k+1} - v_k) / dt`` (the mean acceleration over the step, so the velocities are
    exactly consistent; its magnitude is at most ``v^2 |curvature|``) and the last entry is the centripetal
    acceleration that keeps the vehicle on the target circle.

    ``path`` may be a tuple of legs flown one after the other (each starting where the previous one ended); a
    change of heading between legs is a cusp, which only the thesis' own Dubins accounting has.
    """
    legs = path if isinstance(path, tuple) else (path,)
    v = scenario.limits.v_min_mps if speed_mps is None else speed_mps
    length = float(sum(leg.length_m for leg in legs))
    duration = length / v
    n = max(1, math.ceil(duration / sample_dt_s - 1e-9))
    t = np.linspace(0.0, duration, n + 1)
    s_all = t * v
    pos = np.empty((t.size, 2))
    heading = np.empty(t.size)
    s0 = 0.0
    for i, leg in enumerate(legs):
        mask = (s_all >= s0) if i == len(legs) - 1 else (s_all >= s0) & (s_all < s0 + leg.length_m)
        pos[mask], heading[mask], _ = leg.sample(s_all[mask] - s0)
        s0 += leg.length_m
    vel = v * np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    acc = np.empty_like(vel)
    dt = duration / n
    acc[:-1] = (vel[1:] - vel[:-1]) / dt
    radial = scenario.circle.centre_ne - pos[-1]
    acc[-1] = (v * v / scenario.circle.radius_m) * radial / max(float(np.linalg.norm(radial)), 1e-12)
    samples = PlanSamples.from_arrays(t, pos, vel, acc)
    gap = None if lower_bound_m is None or lower_bound_m <= 0.0 else (length - lower_bound_m) / lower_bound_m
    return Plan(
        id=scenario.id,
        status=status,
        cost_kind="distance",
        cost=length,
        length_m=length,
        duration_s=duration,
        lower_bound_m=lower_bound_m,
        gap=gap,
        arrival_direction=arrival_direction,
        message=message,
        samples=samples,
        planner=planner,
    )


def infeasible_plan(scenario: Scenario, *, planner: str, message: str) -> Plan:
    return Plan(id=scenario.id, status="infeasible", cost_kind="distance", message=message, planner=planner)
