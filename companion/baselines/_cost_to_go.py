"""The exact Dubins-to-circle length as a fast lookup, for costing thousands of receding-horizon nodes.

The shortest curvature-bounded path from a pose to a tangent pose on a circle depends only on the pose's distance
``d`` from the circle's centre and its heading relative to the outward radial, ``beta`` (the problem is invariant
under rotation about the centre). :func:`dubins_table` tabulates it over a ``(d, beta)`` grid with the six-word
Dubins formulas of :mod:`companion.planner.dubins`, minimised over the arrival point (a sweep of 96 arrival angles
and two zoom rounds, vectorised over all grid poses); :meth:`DubinsTable.lookup` interpolates bilinearly (periodic
in ``beta``). Beyond the table's last distance the value is extended by the extra radial distance.

Its error against :func:`companion.planner.dubins.shortest_path_to_circle` is measured in the tests (typically
well under a metre, a few metres where the exact length jumps with heading next to the circle). Being the exact
length of the continuous problem, which every path made of the receding horizon's primitives also belongs to, it
is admissible up to that interpolation error.

Internally the ``x = east, y = north`` frame of :mod:`companion.planner.dubins` (angles ccw from +x); inputs and
outputs of :meth:`DubinsTable.lookup` are local NED. Pure (the cache only memoises).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from companion.planner.dubins import word_lengths

FloatArray = NDArray[np.float64]
TWO_PI = 2.0 * math.pi

N_BETA = 180
N_SWEEP = 48


@dataclass(frozen=True, slots=True)
class DubinsTable:
    """Exact Dubins-to-circle lengths (m) on a ``(d, beta)`` grid for one turn radius, circle radius and directions."""

    d_m: FloatArray  # (n_d,) increasing, from 0
    table_m: FloatArray  # (n_d, N_BETA + 1), last column = first (periodic)

    def lookup(self, pos_ne: FloatArray, psi_rad: FloatArray, centre_ne: FloatArray) -> FloatArray:
        """Interpolated length from poses (local NED, heading from north towards east) to the circle, m."""
        rel = pos_ne - centre_ne
        d = np.hypot(rel[..., 0], rel[..., 1])
        gamma = np.arctan2(rel[..., 0], rel[..., 1])  # bearing of the pose from the centre, ccw from east
        theta = math.pi / 2.0 - psi_rad  # heading, ccw from east
        beta = np.mod(theta - gamma, TWO_PI) * (N_BETA / TWO_PI)
        j = np.minimum(np.floor(beta).astype(np.int64), N_BETA - 1)
        fb = beta - j
        d_top = self.d_m[-1]
        dc = np.minimum(d, d_top)
        i = np.clip(np.searchsorted(self.d_m, dc, side="right") - 1, 0, len(self.d_m) - 2)
        fd = (dc - self.d_m[i]) / (self.d_m[i + 1] - self.d_m[i])
        t = self.table_m
        v = (1 - fd) * ((1 - fb) * t[i, j] + fb * t[i, j + 1]) + fd * ((1 - fb) * t[i + 1, j] + fb * t[i + 1, j + 1])
        return v + np.maximum(d - d_top, 0.0)


def _lengths(d_r: FloatArray, beta: FloatArray, phi: FloatArray, rc_r: float, ccw: bool) -> FloatArray:
    """Shortest word length (in turn radii) from poses at ``(d_r, 0)`` heading ``beta`` to arrival angles ``phi``."""
    gx = rc_r * np.cos(phi)
    gy = rc_r * np.sin(phi)
    th1 = phi + (math.pi / 2.0 if ccw else -math.pi / 2.0)
    dx = gx - d_r
    dy = gy
    dist = np.hypot(dx, dy)
    line = np.arctan2(dy, dx)
    alpha = np.mod(beta - line, TWO_PI)
    b = np.mod(th1 - line, TWO_PI)
    segs = word_lengths(alpha, b, dist)
    total = segs.sum(axis=1)
    return np.nanmin(np.where(np.isnan(total), np.inf, total), axis=0)


def _min_over_arrival(d_r: FloatArray, beta: FloatArray, rc_r: float, ccw: bool) -> FloatArray:
    phi = np.linspace(0.0, TWO_PI, N_SWEEP, endpoint=False)
    vals = _lengths(d_r[:, None], beta[:, None], phi[None, :], rc_r, ccw)
    best_phi = phi[np.argmin(vals, axis=1)]
    best = np.min(vals, axis=1)
    half = TWO_PI / N_SWEEP
    offsets = np.linspace(-1.0, 1.0, 7)
    for _ in range(3):
        grid = best_phi[:, None] + half * offsets[None, :]
        vals = _lengths(d_r[:, None], beta[:, None], grid, rc_r, ccw)
        k = np.argmin(vals, axis=1)
        best_phi = grid[np.arange(len(k)), k]
        best = np.minimum(best, vals[np.arange(len(k)), k])
        half *= 0.25
    return best


@lru_cache(maxsize=16)
def dubins_table(
    turn_radius_m: float, circle_radius_m: float, directions: tuple[str, ...], d_max_m: float
) -> DubinsTable:
    """Tabulate the shortest path to the circle for ``directions`` (``("cw",)``, ``("ccw",)`` or both).

    Grid: 10 m steps in distance up to ``circle_radius + 3 turn_radius``, then 25 m steps up to ``d_max_m``; 2 deg
    in relative heading.
    """
    r = float(turn_radius_m)
    near = circle_radius_m + 3.0 * r
    d_m = np.unique(
        np.concatenate([np.arange(0.0, near, 20.0), np.arange(near, max(d_max_m, near + 100.0) + 50.0, 50.0)])
    )
    beta = np.arange(N_BETA) * (TWO_PI / N_BETA)
    dd, bb = np.meshgrid(d_m, beta, indexing="ij")
    flat_d = dd.ravel() / r
    flat_b = bb.ravel()
    cw = np.empty(flat_d.shape)
    chunk = 1500
    for start in range(0, flat_d.size, chunk):
        sl = slice(start, start + chunk)
        cw[sl] = _min_over_arrival(flat_d[sl], flat_b[sl], circle_radius_m / r, ccw=False)
    cw_m = (cw * r).reshape(dd.shape)
    # mirror symmetry about the radial line: ccw arrival from heading beta = cw arrival from heading -beta
    ccw_m = cw_m[:, (-np.arange(N_BETA)) % N_BETA]
    table = np.full(dd.shape, np.inf)
    if "cw" in directions:
        table = np.minimum(table, cw_m)
    if "ccw" in directions:
        table = np.minimum(table, ccw_m)
    table = np.concatenate([table, table[:, :1]], axis=1)
    return DubinsTable(d_m, table)


def completion_cost_to_go(
    pos_ne: FloatArray,
    psi_rad: FloatArray,
    centre_ne: FloatArray,
    radius_m: float,
    directions: tuple[str, ...],
    turn_radius_m: float,
) -> FloatArray:
    """Length of the shortest turn-then-tangent completion from each pose onto the circle, m (inf if none).

    An arc of radius ``turn_radius_m`` (left or right) from the pose, then the straight common tangent of that
    turn circle and the target circle that joins it in an allowed direction: a path the primitives can fly (but
    for a fraction of a step), so never shorter than the exact length. Local NED; vectorised over poses.
    """
    r = float(turn_radius_m)
    t = np.stack([np.cos(psi_rad), np.sin(psi_rad)], axis=-1)
    right = np.stack([-t[:, 1], t[:, 0]], axis=-1)
    best = np.full(pos_ne.shape[0], np.inf)
    for sigma in (1, -1):  # +1: right turn (cw seen from above), -1: left turn (ccw)
        o = pos_ne + sigma * r * right
        d_vec = centre_ne - o
        d = np.hypot(d_vec[:, 0], d_vec[:, 1])
        u_now = (pos_ne - o) / r
        for direction in directions:
            k = radius_m * sigma * (1 if direction == "cw" else -1) - r
            ok = d > max(abs(k), 1e-9)
            d_s = np.where(ok, d, 1.0)
            e = d_vec / d_s[:, None]
            cos_a = np.clip(-k / d_s, -1.0, 1.0)
            sin_a = -sigma * np.sqrt(1.0 - cos_a * cos_a)
            perp_e = np.stack([-e[:, 1], e[:, 0]], axis=-1)
            u0 = cos_a[:, None] * e + sin_a[:, None] * perp_e
            cross = u_now[:, 0] * u0[:, 1] - u_now[:, 1] * u0[:, 0]
            dot = np.sum(u_now * u0, axis=-1)
            arc = np.mod(sigma * np.arctan2(cross, dot), TWO_PI)
            arc = np.where(arc > TWO_PI - 1e-9, 0.0, arc)
            line = np.sqrt(np.maximum(d_s * d_s - k * k, 0.0))
            best = np.minimum(best, np.where(ok, r * arc + line, np.inf))
    return best
