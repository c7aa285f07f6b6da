"""Plan geometry for path-indexed executors (pure): a plan as a sampled path, projection onto it, and the circle.

A :class:`SampledPath` is the transfer of a :class:`companion.service._schedule.PlanSegment` resampled finely
(``substeps`` points per planner step, each evaluated exactly from the plan's zero-order-hold model), with at
every vertex the arc length ``s_m`` from the plan's start, the unit tangent (direction of travel), the signed
curvature ``kappa_inv_m`` (> 0 turning right, i.e. ``cw`` seen from above) and the planned speed. Local NED,
horizontal only.

:func:`project` finds the point of the path nearest to the vehicle inside a window of arc length around the
last progress (so a path that comes close to itself never makes the progress jump), interpolating tangent,
curvature and speed linearly along the chord. The chord error is the sagitta ``L^2 / (8 R)``: a few millimetres
for the 5 m chords of a 500 m turn.

:func:`project_circle` is the same for the target circle. The cross-track error is signed: > 0 when the vehicle
is to the right of the direction of travel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from companion.service._schedule import PlanSegment

__all__ = ["PathPoint", "SampledPath", "project", "project_circle", "sample_segment"]

_DEFAULT_SUBSTEPS = 4


@dataclass(frozen=True, slots=True, eq=False)
class SampledPath:
    """Vertices of the transfer (local NED, horizontal), with arc length, tangent, curvature, speed, time."""

    p_ne_m: NDArray[np.float64]  # (n, 2)
    s_m: NDArray[np.float64]  # (n,) arc length from the start
    tangent_ne: NDArray[np.float64]  # (n, 2) unit, direction of travel
    kappa_inv_m: NDArray[np.float64]  # (n,) signed curvature, > 0 turning right (cw)
    speed_mps: NDArray[np.float64]  # (n,)
    t_s: NDArray[np.float64]  # (n,) vehicle time the plan's clock puts on each vertex

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1])

    def point_at(self, s_m: float) -> PathPoint:
        """The path at arc length ``s_m`` (clamped to the path), with zero cross-track error."""
        s = min(max(s_m, 0.0), self.length_m)
        i = int(np.clip(np.searchsorted(self.s_m, s, side="right") - 1, 0, len(self.s_m) - 2))
        ds = float(self.s_m[i + 1] - self.s_m[i])
        u = (s - float(self.s_m[i])) / ds if ds > 0 else 0.0
        return _interp(self, i, u, 0.0)


@dataclass(frozen=True, slots=True)
class PathPoint:
    """A point of a path (local NED, horizontal) and what a path follower needs there."""

    s_m: float
    position_ne_m: tuple[float, float]
    tangent_ne: tuple[float, float]  # unit
    kappa_inv_m: float  # signed, > 0 turning right (cw)
    speed_mps: float
    cross_track_m: float  # of the vehicle that was projected, > 0 right of the path
    t_s: float = math.nan

    @property
    def course_rad(self) -> float:
        """Course over ground of the tangent, from north towards east."""
        return math.atan2(self.tangent_ne[1], self.tangent_ne[0])


def sample_segment(seg: PlanSegment, *, substeps: int = _DEFAULT_SUBSTEPS) -> SampledPath:
    """The plan segment's path, ``substeps`` points per planner step (exact under the plan's ZOH model)."""
    t = np.asarray(seg.t_rel_s, float)
    n = len(t) - 1
    if n < 1:
        raise ValueError("a plan needs at least one step")
    frac = np.arange(substeps, dtype=float) / substeps
    dt = np.diff(t)
    tau = (dt[:, None] * frac[None, :]).reshape(-1)  # (n * substeps,)
    k = np.repeat(np.arange(n), substeps)
    p0, v0, a0 = seg.p_ne_m[k], seg.v_ne_mps[k], seg.a_ne_mps2[k]
    p = p0 + v0 * tau[:, None] + 0.5 * a0 * tau[:, None] ** 2
    v = v0 + a0 * tau[:, None]
    a = a0
    t_all = t[k] + tau
    # the end point, with the arrival acceleration (the planner's last control keeps the circle)
    p = np.vstack([p, seg.p_ne_m[-1]])
    v = np.vstack([v, seg.v_ne_mps[-1]])
    a = np.vstack([a, seg.a_ne_mps2[-1]])
    t_all = np.append(t_all, t[-1])
    speed = np.hypot(v[:, 0], v[:, 1])
    safe = np.where(speed > 1e-9, speed, 1.0)
    tangent = v / safe[:, None]
    kappa = np.where(speed > 1e-9, (v[:, 0] * a[:, 1] - v[:, 1] * a[:, 0]) / safe**3, 0.0)
    chord = np.hypot(*np.diff(p, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(chord)])
    return SampledPath(p, s, tangent, kappa, speed, t_all + seg.t0_s)


def _interp(path: SampledPath, i: int, u: float, cross_track_m: float) -> PathPoint:
    p = path.p_ne_m[i] + u * (path.p_ne_m[i + 1] - path.p_ne_m[i])
    tv = path.tangent_ne[i] + u * (path.tangent_ne[i + 1] - path.tangent_ne[i])
    norm = math.hypot(float(tv[0]), float(tv[1]))
    if norm < 1e-9:  # a reversal between vertices (never in a plan with v_min > 0): the chord's direction
        tv = path.p_ne_m[i + 1] - path.p_ne_m[i]
        norm = max(math.hypot(float(tv[0]), float(tv[1])), 1e-9)
    kappa = float(path.kappa_inv_m[i] + u * (path.kappa_inv_m[i + 1] - path.kappa_inv_m[i]))
    speed = float(path.speed_mps[i] + u * (path.speed_mps[i + 1] - path.speed_mps[i]))
    t = float(path.t_s[i] + u * (path.t_s[i + 1] - path.t_s[i]))
    s = float(path.s_m[i] + u * (path.s_m[i + 1] - path.s_m[i]))
    return PathPoint(
        s, (float(p[0]), float(p[1])), (float(tv[0]) / norm, float(tv[1]) / norm), kappa, speed, cross_track_m, t
    )


def project(
    path: SampledPath,
    point_ne_m: tuple[float, float],
    *,
    s_hint_m: float = 0.0,
    back_m: float = 50.0,
    ahead_m: float = 400.0,
) -> PathPoint:
    """The point of ``path`` nearest to ``point_ne_m`` with arc length in ``[s_hint - back, s_hint + ahead]``.

    Returns it with the signed cross-track error of ``point_ne_m`` (> 0 right of the path). Before the start or
    past the end the nearest point is the end point itself; the cross-track error is then the distance along
    the end's normal (the along-track offset is not an error of the path follower).
    """
    s = path.s_m
    lo = max(int(np.searchsorted(s, s_hint_m - back_m, side="right")) - 1, 0)
    hi = min(int(np.searchsorted(s, s_hint_m + ahead_m, side="left")) + 1, len(s) - 1)
    if hi <= lo:
        hi = min(lo + 1, len(s) - 1)
        lo = hi - 1
    a = path.p_ne_m[lo:hi]
    b = path.p_ne_m[lo + 1 : hi + 1]
    q = np.asarray(point_ne_m, float)
    ab = b - a
    den = np.einsum("ij,ij->i", ab, ab)
    u = np.clip(np.einsum("ij,ij->i", q - a, ab) / np.where(den > 0, den, 1.0), 0.0, 1.0)
    d = a + u[:, None] * ab - q
    j = int(np.argmin(np.einsum("ij,ij->i", d, d)))
    pt = _interp(path, lo + j, float(u[j]), 0.0)
    dn, de = float(q[0]) - pt.position_ne_m[0], float(q[1]) - pt.position_ne_m[1]
    cross = pt.tangent_ne[0] * de - pt.tangent_ne[1] * dn
    return PathPoint(pt.s_m, pt.position_ne_m, pt.tangent_ne, pt.kappa_inv_m, pt.speed_mps, cross, pt.t_s)


def project_circle(
    centre_ne_m: tuple[float, float],
    radius_m: float,
    direction: str,
    point_ne_m: tuple[float, float],
    *,
    speed_mps: float,
) -> PathPoint:
    """The point of the circle nearest to ``point_ne_m``: tangent in ``direction``, curvature +-1/R (+ for cw).

    ``s_m`` is the phase (rad, from north towards east) times the radius; the cross-track error is > 0 right of
    the direction of travel (inside for cw, outside for ccw). At the centre itself the phase is taken as 0.
    """
    if radius_m <= 0.0 or direction not in ("cw", "ccw"):
        raise ValueError(f"circle needs radius > 0 and direction cw/ccw, got {radius_m}, {direction!r}")
    dn, de = point_ne_m[0] - centre_ne_m[0], point_ne_m[1] - centre_ne_m[1]
    dist = math.hypot(dn, de)
    phi = math.atan2(de, dn) if dist > 1e-9 else 0.0
    c, s = math.cos(phi), math.sin(phi)
    sign = 1.0 if direction == "cw" else -1.0
    tangent = (-s * sign, c * sign)
    pos = (centre_ne_m[0] + radius_m * c, centre_ne_m[1] + radius_m * s)
    cross = -sign * (dist - radius_m)
    return PathPoint(phi * radius_m, pos, tangent, sign / radius_m, speed_mps, cross)
