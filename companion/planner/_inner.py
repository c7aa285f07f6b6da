"""The inner solve of the split optimiser: optimal controls at a fixed final time (thesis Section 3.4.3).

The unknowns are the N zero-order-hold accelerations ``a_k`` (local NED, m/s^2). The states are linear in them
(thesis eqs. 3.69-3.72):

    v_k = v_0 + h sum_{j<k} a_j
    p_N = p_0 + N h v_0 + h^2 sum_j (N - j - 1/2) a_j

SLSQP is handed them through a linear, invertible change of variables: the velocity increments
``z_k = v_{k+1} - v_0 = h sum_{j<=k} a_j`` (scaled by ``v_ref``), so that ``a_k = (z_k - z_{k-1}) / h``. The
problem, its optimum and the states are unchanged; what changes is its conditioning. In the accelerations an
early control moves every later state, the Hessian is dense and its condition number grows like N^2, and
SLSQP's quasi-Newton update, which starts from the identity, needs many iterations to learn it; in the increments
every constraint of step k depends on ``z_{k-1}`` and ``z_k`` only, and the same solves take two to four times
fewer iterations (measured on the random benchmark). Every derivative is still exact: ``dG/dv_k`` and ``dG/da_k``
are worked out in closed form and carried through the change of variables, never finite differences.

Constraints (all as ``g >= 0`` or ``g = 0``, scaled to be of order one):

* speed at every sample and at every step's midpoint (speed squared is convex along a step, so its maximum is
  at the samples); between samples the limits hold within ``between_slack`` (0.25 %; the interface allows 2 %)
  so that a zero-order-hold path can follow an arc of exactly the minimum radius (it dips slightly in speed and
  so tightens between samples);
* the body-frame acceleration box at every sample (x along the velocity, y to its right);
* curvature ``|v x a| / |v|^3 <= 1 / r_min`` at the sample, and within the slack at the middle and the end
  of every step (``v x a`` is constant along a zero-order-hold step, so curvature peaks where speed is lowest);
* speed and curvature at each step's *slowest point* ``v + tau* a``, ``tau* = clip(-(v . a) / |a|^2, 0, h)``,
  within ``slowest_slack`` (1 %). Middle and end are not enough: braking through a turn puts the slowest point
  anywhere in the step (issue 10 row 14: at 3/4 of a 1.93 s step, a 49.01 m turn for r_min 50 m, beyond the
  2 % the check allows). Holding the true worst point makes the 2 % a guarantee, not a hope; the middle and end
  rows stay because SLSQP converges much better with them (the same plans, measured on the random benchmark);
* a vehicle that can hover (``v_min = 0``, ``hover_accel_mps2 > 0``) is held above the hover speed at every
  sample after the start (the solver's ``v_min``); a start below it has no heading, so its first step is free
  of the body box, speed floor and curvature rows and limited in norm instead, ``|a_0| <= hover_accel_mps2``
  (:func:`companion.dynamics.saturate_accel`'s hover rule);
* arrival: on the circle, tangent to it, in the asked direction, and slow enough to stay on it
  (``|v_N|^2 <= a_lat * R``, with the lateral limit on the side the orbit turns).

Costs: ``distance`` is the Simpson-rule length of the zero-order-hold path (exact to ~1e-7 relative for these
steps); ``speed`` is the exact integral of speed squared; ``time`` uses distance at fixed final time, since the
final time itself is the outer search's business.

The solver is scipy's SLSQP, with all functions evaluated together once per iterate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

# before SciPy, whose OpenBLAS reads the thread count as it loads (companion.planner._blas)
import companion.planner._blas  # noqa: F401

# isort: split
from scipy.optimize import OptimizeResult, minimize

from companion.dynamics import zoh_propagate
from companion.planner._budget import budget_clock

FloatArray = NDArray[np.float64]

#: SLSQP runs on the working set at most this many times (each time with the rows it left the feasible set by)
WORKING_SET_PASSES = 4
#: a problem of more steps starts from the rows within this (scaled) distance of their bound instead of ``screen``:
#: its subproblem's cost grows with the rows times the square of the variables, and a long transfer's warm start
#: has hundreds of rows between 0.2 and 0.4 that never bind (random-3-190, 95 steps: 644 -> 382 rows, the same
#: 8 iterations, 369 -> 193 ms); a short transfer keeps ``screen`` (at 0.2 random-1-151 lost its certificate)
LONG_STEPS = 48
LONG_SCREEN = 0.2


@dataclass(frozen=True, slots=True)
class SolverLimits:
    """Limits as the solver sees them: already shrunk by the safety margin."""

    v_min_mps: float
    v_max_mps: float
    ax_lo: float
    ax_hi: float
    ay_lo: float
    ay_hi: float
    r_min_m: float
    a_lat_max_mps2: float
    between_slack: float = (
        0.0025  #: allowed excess of speed/curvature limits between samples (the interface allows 2 %)
    )
    #: ... at the slowest point of each step, where both are worst (held exactly there, so well inside the 2 %)
    slowest_slack: float = 0.01
    #: > 0 for a vehicle that can hover (v_min 0): the norm bound on a hover start's first control, m/s^2
    hover_accel_mps2: float = 0.0


def implied_rows(lim: SolverLimits, v0_mps: float) -> tuple[tuple[bool, bool], tuple[bool, bool]]:
    """Which lateral and curvature rows the problem needs: ``((right, left), (cw, ccw))``, False where the other
    family's rows imply them (the feasible set is the same without them, and SLSQP's subproblem, whose cost grows
    with its rows, is smaller).

    Along a step ``v x a = c`` is constant, so at any point ``w`` of it the body-y acceleration is ``c / |w|`` and
    the curvature ``c / |w|^3 = a_y / |w|^2``. Every speed row holds ``|w| <= V = max(v_max, |v0|)`` at the samples,
    and so on the whole step (``|w|^2`` is convex in time). So where the turn radius limit holds (curvature
    ``<= 1 / r`` at the sample, ``(1 + slack) / r`` at the middle and end), ``a_y <= V^2 / r`` there, within the same
    factor: the lateral rows of a side whose box is at least ``V^2 / r`` follow. Likewise the speed rows hold ``|w|
    >= u`` at the samples (``u = min(v_min, |v0|)``) and ``u (1 - slack)`` at the middle, so where the lateral box
    holds, the curvature there is at most ``a_y / (u (1 - slack))^2``: the curvature rows of a side whose box gives
    at most ``1 / r`` at that speed follow. The slowest point's curvature rows always stay (no lateral row is held
    there). Each test keeps a 0.1 % margin so that the rows' own tolerance (``feas_tol``) cannot open a gap.
    """
    r = lim.r_min_m
    if r <= 0.0:
        return (True, True), (True, True)
    margin = 1.0 - 1e-3
    v_hi2 = max(lim.v_max_mps, v0_mps) ** 2
    u2 = (min(lim.v_min_mps, v0_mps) * (1.0 - lim.between_slack)) ** 2
    right, left = lim.ay_hi, -lim.ay_lo  # cw turns are to body +y, ccw to body -y

    def lateral(a: float) -> bool:
        return not v_hi2 / r <= a * margin

    def curvature(a: float) -> bool:
        return not (u2 > 0.0 and a / u2 <= margin / r)

    return (lateral(right), lateral(left)), (curvature(right), curvature(left))


@dataclass(frozen=True, slots=True)
class InnerResult:
    t_f_s: float
    x: FloatArray  # scaled controls, (2N,)
    accel_ne: FloatArray  # (N, 2)
    cost: float
    success: bool
    n_iter: int
    message: str


class InnerProblem:
    """The fixed-final-time problem for one (start, circle, limits, N, t_f)."""

    def __init__(
        self,
        *,
        p0_ne: FloatArray,
        v0_ne: FloatArray,
        centre_ne: FloatArray,
        radius_m: float,
        dir_sign: float,
        limits: SolverLimits,
        n_steps: int,
        t_f_s: float,
        cost: str,
        length_ref_m: float,
    ) -> None:
        self.p0 = np.asarray(p0_ne, dtype=float)
        self.v0 = np.asarray(v0_ne, dtype=float)
        self.c = np.asarray(centre_ne, dtype=float)
        self.R = float(radius_m)
        self.dir = float(dir_sign)  # +1 cw, -1 ccw (sign of cross(r, v) in NED)
        self.lim = limits
        self.N = int(n_steps)
        self.T = float(t_f_s)
        self.h = self.T / self.N
        self.cost = cost
        self.a_ref = max(limits.ax_hi, -limits.ax_lo, limits.ay_hi, -limits.ay_lo)
        self.L_ref = max(length_ref_m, 1.0)
        self.v_ref = 0.5 * (limits.v_min_mps + limits.v_max_mps)
        n = self.N
        self.idx = np.arange(n)
        self.wp = self.h * self.h * (n - self.idx - 0.5)  # d p_N / d a_j
        self._cache_key: bytes | None = None
        self._cache: tuple[Any, ...] | None = None
        self._keep_lateral, self._keep_curvature = implied_rows(limits, float(np.hypot(*self.v0)))
        # a hover start (a vehicle that can hover, starting below the hover speed): its first step has no
        # heading, so the body box, the speed floor and the curvature do not apply there; its acceleration is
        # limited in norm instead (the dynamics' hover rule, :func:`companion.dynamics.saturate_accel`)
        self.hover0 = limits.hover_accel_mps2 > 0.0 and float(self.v0 @ self.v0) < limits.v_min_mps**2
        # constants of _compute, once per problem instead of once per evaluation
        self._wp_col = self.wp[:, None]
        self._between_dt_s = np.array([0.5 * self.h, self.h])[:, None, None]  # middle and end of a step
        r = limits.r_min_m
        r_between = r / (1.0 + limits.between_slack)
        r_slowest = r / (1.0 + limits.slowest_slack)
        self._curv_radius_m = np.array([r, r_between, r_between, r_slowest])[:, None]  # sample, middle, end, slowest
        self._curv_radius3_m = 3.0 * self._curv_radius_m
        self._curv_dt_s = np.zeros((4, n, 1))
        self._curv_dt_s[1] = 0.5 * self.h
        self._curv_dt_s[2] = self.h
        self._layout_rows()

    @property
    def keep_lateral(self) -> tuple[bool, bool]:
        """Which lateral rows the problem holds, ``(right, left)`` (:func:`implied_rows`)."""
        return self._keep_lateral

    @keep_lateral.setter
    def keep_lateral(self, keep: tuple[bool, bool]) -> None:
        self._keep_lateral = keep
        self._layout_rows()

    @property
    def keep_curvature(self) -> tuple[bool, bool]:
        """Which curvature rows the problem holds, ``(cw, ccw)`` (:func:`implied_rows`)."""
        return self._keep_curvature

    @keep_curvature.setter
    def keep_curvature(self, keep: tuple[bool, bool]) -> None:
        self._keep_curvature = keep
        self._layout_rows()

    def _layout_rows(self) -> None:
        """Where each per-step family goes in the inequality rows (``n_step_rows`` families of N rows).

        The order is the constraint order SLSQP sees: speed ceiling and floor at the end, speed at the middle and
        at the slowest point, body x box, body y box (kept sides), a hover start's norm row, lateral acceleration
        at the middle and at the end (kept sides), curvature at the sample, middle, end and slowest point (cw then
        ccw, kept sides; the slowest point keeps both), a hover start's two curvature rows.
        """
        keep_right, keep_left = self.keep_lateral
        n_side = keep_right + keep_left
        held = [2, 3, 4, 5, *range(6, 6 + n_side)]  # rows that do not apply to a hover start's first step
        i = 6 + n_side + self.hover0
        held += range(i, i + 2 * n_side)
        i += 2 * n_side
        cw_rows: list[int] = []
        cw_pts: list[int] = []
        ccw_rows: list[int] = []
        ccw_pts: list[int] = []
        first = i
        if self.lim.r_min_m > 0.0:
            for point, (cw, ccw) in enumerate((self.keep_curvature,) * 3 + ((True, True),)):
                if cw:
                    cw_rows.append(i)
                    cw_pts.append(point)
                    i += 1
                if ccw:
                    ccw_rows.append(i)
                    ccw_pts.append(point)
                    i += 1
            held += range(first, i)
        self._n_curv_rows = i - first
        self._curv_rows = ((_index(cw_rows), _index(cw_pts)), (_index(ccw_rows), _index(ccw_pts)))
        if self.lim.r_min_m > 0.0 and self.hover0:
            i += 2
        self.n_step_rows = i
        self._held_rows = np.array(held, dtype=np.intp)

    # ---- evaluation -------------------------------------------------------------------------------------------
    def states(self, accel_ne: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Positions and velocities (N+1, 2, local NED) from controls (N, 2): the shared dynamics function."""
        return zoh_propagate(self.p0, self.v0, accel_ne, self.h)

    # ---- the change of variables (module docstring) ----------------------------------------------------------
    def controls(self, x: FloatArray) -> FloatArray:
        """Zero-order-hold accelerations (N, 2, local NED, m/s^2) from the scaled velocity increments ``x``."""
        z = x.reshape(self.N, 2) * self.v_ref
        a = np.empty_like(z)
        a[0] = z[0]
        np.subtract(z[1:], z[:-1], out=a[1:])
        a /= self.h
        return a

    def variables(self, accel_ne: FloatArray) -> FloatArray:
        """The inverse of :meth:`controls`: scaled velocity increments (2N,) from accelerations (N, 2)."""
        return (self.h * np.cumsum(np.asarray(accel_ne, dtype=float), axis=0) / self.v_ref).reshape(-1)

    def _pull_back(self, d_da: FloatArray) -> FloatArray:
        """Derivatives with respect to the accelerations (..., N, 2) -> with respect to ``x`` (..., 2N).

        ``a_k = (z_k - z_{k-1}) / h``, so ``d/dz_j = (d/da_j - d/da_{j+1}) / h`` (the last without the second term).
        """
        out = np.array(d_da, dtype=float, copy=True)
        out[..., :-1, :] -= d_da[..., 1:, :]
        out *= self.v_ref / self.h
        return out.reshape(*out.shape[:-2], 2 * self.N)

    def _evaluate(self, x: FloatArray) -> tuple[Any, ...]:
        key = x.tobytes()
        if key == self._cache_key and self._cache is not None:
            return self._cache
        # a trial iterate may pass through zero speed; the values are then huge, not NaN, and SLSQP backs off
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            out = self._compute(x)
        self._cache_key = key
        self._cache = out
        return out

    def _compute(self, x: FloatArray) -> tuple[Any, ...]:
        """Every value and derivative at ``x``, the per-step rows written straight into preallocated arrays.

        Each expression is evaluated as the list-and-stack version it replaced did, operand for operand (floating
        point is not associative): batching a family's points into one array, or negating a quotient instead of
        dividing a negated numerator, gives the same bits, and the plans are bit-identical (checked on the thesis
        set and the random benchmark).
        """
        lim = self.lim
        N, h, A = self.N, self.h, self.a_ref
        hover0 = self.hover0
        a = self.controls(x)
        v_all = np.empty((N + 1, 2))
        v_all[0] = self.v0
        v_all[1:] = self.v0 + h * np.cumsum(a, axis=0)
        v = v_all[:-1]
        v1 = v_all[1:]
        # the four points of each step the rows hold: the sample v, the middle m, the end v1 and the slowest point wl
        W = np.empty((4, N, 2))
        W[0] = v
        W[1] = v + 0.5 * h * a
        W[2] = v1
        m = W[1]
        # the slowest point of each step: |v + tau a|^2 is a convex quadratic in tau, least at
        # tau* = clip(-(v . a) / |a|^2, 0, h); speed is lowest and curvature |v x a| / |v(tau)|^3 highest there, so
        # rows at w* = v + tau* a hold both everywhere on the step (within ``slowest_slack``). Their derivatives
        # treat tau* as a constant: inside the step d|w|^2/dtau = 0 there (envelope theorem), and where it is
        # clipped it is locally constant.
        aa = np.einsum("ij,ij->i", a, a)
        va = np.einsum("ij,ij->i", v, a)
        tau = np.clip(-va / np.maximum(aa, 1e-18), 0.0, h)[:, None]
        W[3] = v + tau * a
        wl = W[3]
        W2 = np.einsum("kij,kij->ki", W, W)  # squared speeds (4, N), m^2/s^2: the same bits as one einsum per point
        e, q, ql = W2[2], W2[1], W2[3]
        speed = np.maximum(np.sqrt(W2[:3]), 1e-9)  # at the sample, the middle and the end, m/s

        F = self.n_step_rows
        ineq = np.empty(F * N + 2)
        G = ineq[: F * N].reshape(F, N)  # row f * N + k: family f at step k (the order SLSQP sees)
        gv = np.empty((F, N, 2))  # d G / d v_k
        ga = np.empty((F, N, 2))  # d G / d a_k

        vmax2, vmin2 = lim.v_max_mps**2, lim.v_min_mps**2
        G[0] = 1.0 - e / vmax2
        gv[0] = -2.0 * v1 / vmax2
        ga[0] = -2.0 * h * v1 / vmax2
        G[1] = e / vmin2 - 1.0
        gv[1] = 2.0 * v1 / vmin2
        ga[1] = 2.0 * h * v1 / vmin2
        vmid2 = (lim.v_min_mps * (1.0 - lim.between_slack)) ** 2
        G[2] = q / vmid2 - 1.0
        gv[2] = 2.0 * m / vmid2
        ga[2] = h * m / vmid2
        vlow2 = (lim.v_min_mps * (1.0 - lim.slowest_slack)) ** 2
        G[3] = ql / vlow2 - 1.0
        gv[3] = 2.0 * wl / vlow2
        ga[3] = 2.0 * tau * wl / vlow2

        s = speed[0]
        t = v / s[:, None]
        nrm = np.empty((N, 2))  # right of the velocity, seen from above
        nrm[:, 0] = -t[:, 1]
        nrm[:, 1] = t[:, 0]
        ax = np.einsum("ij,ij->i", t, a)
        ay = np.einsum("ij,ij->i", nrm, a)
        dc_dv = np.empty((N, 2))  # d (v x a) / d v
        dc_dv[:, 0] = a[:, 1]
        dc_dv[:, 1] = -a[:, 0]
        dc_da = np.empty((N, 2))  # d (v x a) / d a
        dc_da[:, 0] = -v[:, 1]
        dc_da[:, 1] = v[:, 0]
        dax_dv_A = (a - ax[:, None] * t) / s[:, None] / A
        t_A = t / A
        # a negated quotient is the quotient of the negated numerator, to the bit: each pair of rows divides once
        G[4] = (lim.ax_hi - ax) / A
        np.negative(dax_dv_A, out=gv[4])
        np.negative(t_A, out=ga[4])
        G[5] = (ax - lim.ax_lo) / A
        gv[5] = dax_dv_A
        ga[5] = t_A
        keep_right, keep_left = self.keep_lateral
        i = 6
        if keep_right or keep_left:
            day_dv_A = (dc_dv / s[:, None] - (ay / s)[:, None] * t) / A
            nrm_A = nrm / A
        if keep_right:
            G[i] = (lim.ay_hi - ay) / A
            np.negative(day_dv_A, out=gv[i])
            np.negative(nrm_A, out=ga[i])
            i += 1
        if keep_left:
            G[i] = (ay - lim.ay_lo) / A
            gv[i] = day_dv_A
            ga[i] = nrm_A
            i += 1
        if hover0:
            # a hover start's first control is limited in norm (only step 0 has the row; 1 elsewhere)
            ah2 = lim.hover_accel_mps2**2
            G[i] = 1.0
            G[i, :1] = 1.0 - aa[:1] / ah2
            gv[i] = 0.0
            ga[i] = 0.0
            ga[i, :1] = -2.0 * a[:1] / ah2
            i += 1

        c = v[:, 0] * a[:, 1] - v[:, 1] * a[:, 0]
        # lateral acceleration between samples: along a zero-order-hold step v x a stays constant, so the body-y
        # acceleration there is (v x a) / |v(t)|; holding it (within the slack) keeps the flown path's turn
        # radius honest where the lateral box, not r_min, limits the turn. Middle and end in one (2, N) batch;
        # rows: middle (right, left), end (right, left).
        n_side = keep_right + keep_left
        if n_side:
            sw = speed[1:]
            ayw = c / sw
            corr = (c / sw**3)[..., None] * W[1:3]
            dayw_dv_A = (dc_dv / sw[..., None] - corr) / A
            dayw_da_A = (dc_da / sw[..., None] - self._between_dt_s * corr) / A
            stop = i + 2 * n_side
            if keep_right:
                rows = slice(i, stop, n_side)
                G[rows] = (lim.ay_hi * (1.0 + lim.between_slack) - ayw) / A
                np.negative(dayw_dv_A, out=gv[rows])
                np.negative(dayw_da_A, out=ga[rows])
            if keep_left:
                rows = slice(i + keep_right, stop, n_side)
                G[rows] = (ayw - lim.ay_lo * (1.0 + lim.between_slack)) / A
                gv[rows] = dayw_dv_A
                ga[rows] = dayw_da_A
            i = stop
        r = lim.r_min_m
        if r > 0.0:
            # curvature at the four points in one (4, N) batch, each against its own radius (r at the sample,
            # r / (1 + slack) between samples and at the slowest point); rows per point: cw (1 - rho), ccw (1 + rho)
            wn2 = np.maximum(W2, 1e-18)
            wn3 = wn2**1.5
            rr_w = self._curv_radius_m  # (4, 1)
            rho = rr_w * c / wn3
            common = (self._curv_radius3_m * c / (wn3 * wn2))[..., None] * W
            drho_dv = rr_w[..., None] * dc_dv / wn3[..., None] - common
            w_da = self._curv_dt_s  # (4, N, 1): 0, h / 2, h and tau* (this call's; the array is reused)
            w_da[3] = tau
            drho_da = rr_w[..., None] * dc_da / wn3[..., None] - w_da * common
            (cw_rows, cw_pts), (ccw_rows, ccw_pts) = self._curv_rows
            G[cw_rows] = 1.0 - rho[cw_pts]
            gv[cw_rows] = -drho_dv[cw_pts]
            ga[cw_rows] = -drho_da[cw_pts]
            G[ccw_rows] = 1.0 + rho[ccw_pts]
            gv[ccw_rows] = drho_dv[ccw_pts]
            ga[ccw_rows] = drho_da[ccw_pts]
            i += self._n_curv_rows
            if hover0:
                # a hover start's first step turns with curvature |c| / |v(t)|^3; above the hover speed (where
                # the check holds r_min) it is worst where the speed crosses it: hold it there, 3 % below. Only
                # step 0 has the rows: 1 and signed zero derivatives elsewhere, as the old np.where rows had
                w3 = (0.97 * lim.v_min_mps) ** 3
                rho0 = r * c[:1] / w3
                d0v, d0a = r * dc_dv[:1] / w3, r * dc_da[:1] / w3
                G[i : i + 2] = 1.0
                G[i, :1] = 1.0 - rho0
                G[i + 1, :1] = 1.0 + rho0
                gv[i] = -0.0
                ga[i] = -0.0
                gv[i, :1] = -d0v
                ga[i, :1] = -d0a
                gv[i + 1] = 0.0
                ga[i + 1] = 0.0
                gv[i + 1, :1] = d0v
                ga[i + 1, :1] = d0a
                i += 2
        assert i == F
        if hover0:
            # a hover start's first step has no heading: the body box, the speed floor and the curvature rows do
            # not apply there (value 1, derivatives 0)
            held = self._held_rows
            G[held, 0] = 1.0
            gv[held, 0] = 0.0
            ga[held, 0] = 0.0
        # the step rows' Jacobian is built on demand, for the working set only (see jineq_rows)
        jac_pieces = (gv.reshape(F * N, 2), ga.reshape(F * N, 2))

        # terminal; the four arrival Jacobian rows and the gradient share one pull-back
        pulled = np.empty((5, N, 2))
        pN = self.p0 + N * h * self.v0 + np.einsum("j,jk->k", self.wp, a)
        vN = v_all[N]
        rr = pN - self.c
        R, vr = self.R, self.v_ref
        wp = self._wp_col
        eq = np.array([(rr @ rr - R * R) / (2.0 * R), (rr @ vN) / (R * vr)])
        pulled[0] = (rr / R)[None, :] * wp
        pulled[1] = (vN[None, :] * wp + rr[None, :] * h) / (R * vr)
        cross = rr[0] * vN[1] - rr[1] * vN[0]
        d_cross_dr = np.array([vN[1], -vN[0]])
        d_cross_dv = np.array([-rr[1], rr[0]])
        orbit = (lim.ay_hi if self.dir > 0 else -lim.ay_lo) * R  # cw orbits turn right (body +y)
        ineq[-2] = self.dir * cross / (R * vr)
        ineq[-1] = 1.0 - (vN @ vN) / orbit
        pulled[2] = self.dir * (d_cross_dr[None, :] * wp + d_cross_dv[None, :] * h) / (R * vr)
        pulled[3] = -2.0 * vN * h / orbit

        # objective
        if self.cost == "speed":
            f_k = h * W2[0] + h * h * va + h**3 / 3.0 * aa
            df_dv = 2.0 * h * v + h * h * a
            df_da = h * h * v + 2.0 * h**3 / 3.0 * a
            scale = self.L_ref * self.v_ref
        else:
            sm, s1 = speed[1], speed[2]
            f_k = h / 6.0 * (s + 4.0 * sm + s1)
            um, u1 = m / sm[:, None], v1 / s1[:, None]
            df_dv = h / 6.0 * (t + 4.0 * um + u1)
            df_da = h / 6.0 * (2.0 * h * um + h * u1)
            scale = self.L_ref
        f = float(np.sum(f_k)) / scale
        # gradient: df/da_j + h * sum_{k>j} df/dv_k
        rev = np.cumsum(df_dv[::-1], axis=0)[::-1]
        later = np.zeros_like(rev)
        later[:-1] = rev[1:]
        pulled[4] = (df_da + h * later) / scale
        pulled = self._pull_back(pulled)

        return f, pulled[4], eq, pulled[:2], ineq, (jac_pieces, pulled[2:4])

    # ---- scipy callbacks -------------------------------------------------------------------------------------
    def fun(self, x: FloatArray) -> tuple[float, FloatArray]:
        f, g, *_ = self._evaluate(x)
        return f, g

    def eq(self, x: FloatArray) -> FloatArray:
        return np.asarray(self._evaluate(x)[2], dtype=np.float64)

    def jeq(self, x: FloatArray) -> FloatArray:
        return np.asarray(self._evaluate(x)[3], dtype=np.float64)

    def jineq_rows(self, x: FloatArray, rows: NDArray[np.intp]) -> FloatArray:
        """Rows ``rows`` of the inequality Jacobian (w.r.t. the scaled velocity increments ``x``).

        Row ``f * N + k`` of a per-step family depends on step k's velocity ``v_k = v_0 + z_{k-1}`` and control
        ``a_k = (z_k - z_{k-1}) / h`` only: ``dG/dz_k = dG/da_k / h`` and ``dG/dz_{k-1} = dG/dv_k - dG/da_k / h``.
        The last two rows are the arrival's.
        """
        (gv, ga), jterm = self._evaluate(x)[5]
        N, h, vr = self.N, self.h, self.v_ref
        n_steps = gv.shape[0]
        step_rows = rows[rows < n_steps]
        k = step_rows % N
        n = len(step_rows)
        out = np.zeros((len(rows), 2 * N))
        blk = out[:n].reshape(n, N, 2)  # a view: the step rows are written in place
        at = np.arange(n)
        ga_rows = ga[step_rows]
        blk[at, k, :] = ga_rows * (vr / h)
        later = k > 0
        blk[at[later], k[later] - 1, :] = (gv[step_rows[later]] - ga_rows[later] / h) * vr
        term = rows[rows >= n_steps] - n_steps
        out[n:] = jterm[term]
        return out

    def jineq(self, x: FloatArray) -> FloatArray:
        """The whole inequality Jacobian."""
        n_rows = self._evaluate(x)[4].size
        return self.jineq_rows(x, np.arange(n_rows))

    def max_violation(self, x: FloatArray) -> float:
        _, _, eq, _, ineq, _ = self._evaluate(x)
        return float(max(np.max(np.abs(eq)), max(0.0, -float(np.min(ineq)))))

    def solve(
        self,
        x0: FloatArray,
        *,
        max_iter: int,
        ftol: float,
        screen: float = 0.4,
        feas_tol: float = 1e-4,
        deadline: float = math.inf,
    ) -> InnerResult:
        """SLSQP from ``x0``, on a working set of the inequality rows.

        Most of the thirteen per-step inequalities are far from active at any step, and SLSQP's cost grows with
        the rows times the square of the variables, so it is given only the rows within ``screen`` (scaled) of
        their bound at the start; rows that end up violated join the set and the solve resumes from where it
        stopped. The result is then checked against every row by the caller.

        SLSQP does not see the rows outside the set, and once it has left the feasible set through one it can walk
        far outside (a finer-grid refinement from a plan violating 0.25 % between samples ended at a violation of
        10 and failed): the solve is stopped at the first iterate that violates a row outside the set, and resumes
        from it with that row, at most :data:`WORKING_SET_PASSES` times.
        """
        ineq0 = self._evaluate(x0)[4]
        active = ineq0 <= (min(screen, LONG_SCREEN) if self.N > LONG_STEPS else screen)
        active[-2:] = True  # arrival direction and orbit speed
        x = np.asarray(x0, dtype=float)
        nit = 0
        res = None

        last: dict[str, Any] = {"x": x, "nit": 0}

        def stop_at_deadline_or_outside(xk: FloatArray) -> None:
            last["x"], last["nit"] = np.array(xk, dtype=float), last["nit"] + 1
            if budget_clock() > deadline:
                raise StopIteration
            if np.any((self._evaluate(last["x"])[4] < -feas_tol) & ~active):
                raise StopIteration  # it left the feasible set through a row outside the working set: add it

        for _ in range(WORKING_SET_PASSES):
            rows = np.flatnonzero(active)
            last["x"], last["nit"] = x, 0
            res = _minimize_or_stopped(
                last,
                self.fun,
                x,
                jac=True,
                method="SLSQP",
                constraints=[
                    {"type": "eq", "fun": self.eq, "jac": self.jeq},
                    {
                        "type": "ineq",
                        "fun": lambda z, r=rows: self._evaluate(z)[4][r],
                        "jac": lambda z, r=rows: self.jineq_rows(z, r),
                    },
                ],
                options={"maxiter": max(1, max_iter - nit), "ftol": ftol},
                callback=stop_at_deadline_or_outside,
            )
            nit += int(res.nit)
            x = np.asarray(res.x, dtype=float)
            g = self._evaluate(x)[4]
            violated = (g < -feas_tol) & ~active
            if not np.any(violated) or nit >= max_iter or budget_clock() > deadline:
                break
            active |= g <= screen
        assert res is not None
        x = np.asarray(res.x, dtype=float)
        f, *_ = self._evaluate(x)
        scale = self.L_ref * self.v_ref if self.cost == "speed" else self.L_ref
        return InnerResult(
            t_f_s=self.T,
            x=x,
            accel_ne=self.controls(x),
            cost=f * scale,
            success=bool(res.success),
            n_iter=nit,
            message=str(res.message),
        )


def _minimize_or_stopped(last: dict[str, Any], *args: Any, **kwargs: Any) -> Any:
    """``scipy.optimize.minimize``, where a callback's StopIteration ends the solve with the last iterate.

    SciPy >= 1.16 does this itself for SLSQP; older releases (the newest for Python 3.10 is 1.15) let the
    exception escape, so it is turned into the same kind of result here.
    """
    try:
        return minimize(*args, **kwargs)
    except StopIteration:
        return OptimizeResult(x=last["x"], nit=last["nit"], success=False, message="stopped at the deadline")


def _index(idx: list[int]) -> slice | NDArray[np.intp]:
    """Increasing ``idx`` as a slice where it is evenly spaced (a basic index: a view, no gather), else an array."""
    step = idx[1] - idx[0] if len(idx) > 1 else 1
    if idx and step > 0 and idx == list(range(idx[0], idx[-1] + 1, step)):
        return slice(idx[0], idx[-1] + 1, step)
    return np.array(idx, dtype=np.intp)
