"""Warm starts for the shooting solve, from the analytic shortest path to the circle.

The Dubins path gives the shape; a speed profile along it gives the timing:

* ``fast``: accelerate as hard as the body-x box allows, up to ``v_max`` and to the fastest speed each arc's
  lateral acceleration allows, braking in time for the next arc and for a speed at which the circle itself can
  be flown (the ``distance`` and ``time`` costs);
* ``cruise``: the same, but holding speed on the arcs and accelerating only on the straights: with
  zero-order-hold controls, accelerating through a turn at the curvature limit widens it (the curvature
  ``|v x a| / |v|^3`` falls as the speed grows within a step), so this is the profile whose discrete version
  stays closest to the analytic path (the default warm start of the ``distance`` cost);
* ``slow``: brake to ``v_min`` as early as possible and hold it (the ``speed`` cost, thesis Section 3.4.3.3).

The profile is sampled at the shooting grid and turned into zero-order-hold controls by a small linear
least-squares fit of the discrete states to the continuous ones, so the solver starts close to both the path and
the arrival constraints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from companion.planner._inner import SolverLimits
from companion.planner.dubins import DubinsPath

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class SpeedProfile:
    s_m: FloatArray  # arclength grid along the path
    speed_mps: FloatArray
    t_s: FloatArray  # time at each grid point

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])


def speed_profile(
    path: DubinsPath,
    v0_mps: float,
    lim: SolverLimits,
    orbit_radius_m: float,
    mode: str,
    *,
    n: int = 800,
    slow_mps: float | None = None,
) -> SpeedProfile:
    """Speed along ``path`` from ``v0_mps`` (module docstring); ``slow_mps`` is the speed the ``slow`` profile
    holds (default ``lim.v_min_mps``). A start below ``lim.v_min_mps`` (a hover) accelerates from it, on arcs too."""
    v_slow = lim.v_min_mps if slow_mps is None else slow_mps
    from_hover = lim.hover_accel_mps2 > 0.0 and v0_mps < lim.v_min_mps
    length = max(path.length_m, 1e-6)
    s = np.linspace(0.0, length, n + 1)
    ds = s[1] - s[0]
    _, _, kappa = path.sample(s)
    cap = np.full_like(s, lim.v_max_mps)
    turning = np.abs(kappa) > 0
    cap[turning] = np.minimum(lim.v_max_mps, np.sqrt(lim.a_lat_max_mps2 / np.abs(kappa[turning])))
    cap[-1] = min(cap[-1], math.sqrt(lim.a_lat_max_mps2 * orbit_radius_m))
    if mode == "slow":
        cap = np.minimum(cap, v_slow)
    a_up, a_down = lim.ax_hi, -lim.ax_lo
    up = np.full_like(s, a_up)
    if mode == "cruise" and not from_hover:
        up[turning] = 0.0
    v = np.sqrt(_brake_in_time(_accelerate_within(v0_mps**2, cap**2, 2.0 * up[:-1] * ds), 2.0 * a_down * ds))
    if mode == "slow":  # from v0 brake at the limit down to v_min
        v = np.maximum(np.minimum(v, np.sqrt(np.maximum(v0_mps**2 - 2.0 * a_down * s, 0.0))), v_slow)
        v[0] = v0_mps
    if from_hover:
        # from a hover: accelerate at the limit up to the floor the solver keeps (the hover speed)
        v = np.maximum(v, np.minimum(np.sqrt(v0_mps**2 + 2.0 * a_up * s), lim.v_min_mps))
        v[0] = v0_mps
    else:
        v = np.maximum(v, v_slow if mode == "slow" else min(lim.v_min_mps, v0_mps))
    inv = 1.0 / np.maximum(v, 1e-9)
    dt = 0.5 * (inv[1:] + inv[:-1]) * ds
    if from_hover:
        dt[0] = 2.0 * ds / (v[0] + v[1])  # exact for constant acceleration, finite from rest
    t = np.concatenate([[0.0], np.cumsum(dt)])
    return SpeedProfile(s, v, t)


def _accelerate_within(w0: float, cap2: FloatArray, gain: FloatArray) -> FloatArray:
    """The forward pass in speed squared: ``w[0] = w0``, ``w[i+1] = min(cap2[i+1], w[i] + gain[i])``.

    Unrolled, ``w[i] = G[i] + min(w0, min_{1<=j<=i} (cap2[j] - G[j]))`` with ``G`` the running sum of ``gain``
    (accelerate from the last cap that binds), which is a running minimum instead of a Python loop."""
    g = np.concatenate([[0.0], np.cumsum(gain)])
    w: FloatArray = g + np.minimum.accumulate(np.concatenate([[w0], cap2[1:] - g[1:]]))
    return w


def _brake_in_time(w: FloatArray, gain: float | FloatArray) -> FloatArray:
    """The backward pass in speed squared: ``w[i] = min(w[i], w[i+1] + gain[i])`` for i from the second last
    down to 1 (the start and the end keep theirs): :func:`_accelerate_within` over the reversed array."""
    steps = np.broadcast_to(np.asarray(gain, dtype=float), (len(w) - 1,))
    out = w.copy()
    rev = w[:0:-1]  # w[n], ..., w[1]
    out[:0:-1] = _accelerate_within(float(rev[0]), rev, steps[:0:-1][: len(rev) - 1])
    return out


def sample_profile(path: DubinsPath, prof: SpeedProfile, t_f_s: float, n_steps: int) -> tuple[FloatArray, FloatArray]:
    """Continuous positions and velocities (N+1, 2) at the shooting grid, the profile stretched to ``t_f_s``."""
    scale = prof.duration_s / t_f_s
    tk = np.linspace(0.0, t_f_s, n_steps + 1) * scale
    sk = np.interp(tk, prof.t_s, prof.s_m)
    speed = np.interp(sk, prof.s_m, prof.speed_mps) * scale
    pos, heading, _ = path.sample(sk)
    vel = speed[:, None] * np.stack([np.cos(heading), np.sin(heading)], axis=1)
    return pos, vel


def fit_controls(p0: FloatArray, v0: FloatArray, pos_ref: FloatArray, vel_ref: FloatArray, t_f_s: float) -> FloatArray:
    """Zero-order-hold controls (N, 2) whose discrete states best match ``pos_ref``/``vel_ref`` (least squares).

    Velocity errors are weighted by the step so that both terms are in metres; a small smoothness term keeps
    the fit well posed. The least-squares matrix is ``h^2`` times one that depends on N alone, so its
    pseudo-inverse is computed once per N (:func:`_fit_pinv`) and each fit is a matrix product.
    """
    n = len(pos_ref) - 1
    h = t_f_s / n
    k = np.arange(1, n + 1)
    b = np.concatenate(
        [
            pos_ref[1:] - p0[None, :] - (k * h)[:, None] * v0[None, :],
            h * (vel_ref[1:] - v0[None, :]),
            np.zeros((n - 1, 2)),
        ]
    )
    out: FloatArray = _fit_pinv(n) @ b / (h * h)
    return out


@lru_cache(maxsize=64)
def _fit_pinv(n: int) -> FloatArray:
    """Pseudo-inverse of :func:`fit_controls`' least-squares matrix divided by ``h^2`` (it depends on N only):
    rows ``p_k - p_0 - k h v_0 = h^2 sum_j (k - j - 1/2) a_j``, ``h (v_k - v_0) = h^2 sum_{j<k} a_j`` and the
    smoothness rows ``0.05 h^2 (a_j - a_{j+1})``."""
    k = np.arange(1, n + 1)[:, None]
    j = np.arange(n)[None, :]
    mv = 1.0 * (j < k)
    mp = np.clip(k - j - 0.5, 0.0, None) * (j < k)
    smooth = 0.05 * (np.eye(n) - np.eye(n, k=1))[:-1]
    pinv: FloatArray = np.linalg.pinv(np.vstack([mp, mv, smooth]))
    pinv.setflags(write=False)
    return pinv
