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
        self.keep_lateral, self.keep_curvature = implied_rows(limits, float(np.hypot(*self.v0)))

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
        a[1:] = z[1:] - z[:-1]
        return a / self.h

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
        lim = self.lim
        N, h, A = self.N, self.h, self.a_ref
        a = self.controls(x)
        v_all = np.empty((N + 1, 2))
        v_all[0] = self.v0
        v_all[1:] = self.v0 + h * np.cumsum(a, axis=0)
        v = v_all[:-1]
        v1 = v_all[1:]
        m = v + 0.5 * h * a

        G: list[FloatArray] = []
        dGv: list[FloatArray] = []
        dGa: list[FloatArray] = []

        def add(g: FloatArray, gv: FloatArray, ga: FloatArray) -> None:
            G.append(g)
            dGv.append(gv)
            dGa.append(ga)

        # a hover start (a vehicle that can hover, starting below the hover speed): its first step has no
        # heading, so the body box, the speed floor and the curvature do not apply there; its acceleration is
        # limited in norm instead (the dynamics' hover rule, :func:`companion.dynamics.saturate_accel`)
        hover0 = lim.hover_accel_mps2 > 0.0 and float(self.v0 @ self.v0) < lim.v_min_mps**2
        free = np.zeros(N, dtype=bool)
        free[0] = hover0

        def add_held(g: FloatArray, gv: FloatArray, ga: FloatArray) -> None:
            """A row that does not apply to a hover start's first step."""
            if hover0:
                g, gv, ga = np.where(free, 1.0, g), np.where(free[:, None], 0.0, gv), np.where(free[:, None], 0.0, ga)
            add(g, gv, ga)

        e = np.einsum("ij,ij->i", v1, v1)
        q = np.einsum("ij,ij->i", m, m)
        vmax2, vmin2 = lim.v_max_mps**2, lim.v_min_mps**2
        add(1.0 - e / vmax2, -2.0 * v1 / vmax2, -2.0 * h * v1 / vmax2)
        add(e / vmin2 - 1.0, 2.0 * v1 / vmin2, 2.0 * h * v1 / vmin2)
        vmid2 = (lim.v_min_mps * (1.0 - lim.between_slack)) ** 2
        add_held(q / vmid2 - 1.0, 2.0 * m / vmid2, h * m / vmid2)
        # the slowest point of each step: |v + tau a|^2 is a convex quadratic in tau, least at
        # tau* = clip(-(v . a) / |a|^2, 0, h); speed is lowest and curvature |v x a| / |v(tau)|^3 highest there, so
        # rows at w* = v + tau* a hold both everywhere on the step (within ``slowest_slack``). Their derivatives
        # treat tau* as a constant: inside the step d|w|^2/dtau = 0 there (envelope theorem), and where it is
        # clipped it is locally constant.
        aa = np.einsum("ij,ij->i", a, a)
        va = np.einsum("ij,ij->i", v, a)
        tau = np.clip(-va / np.maximum(aa, 1e-18), 0.0, h)[:, None]
        wl = v + tau * a
        ql = np.einsum("ij,ij->i", wl, wl)
        vlow2 = (lim.v_min_mps * (1.0 - lim.slowest_slack)) ** 2
        add_held(ql / vlow2 - 1.0, 2.0 * wl / vlow2, 2.0 * tau * wl / vlow2)

        s = np.maximum(np.sqrt(np.einsum("ij,ij->i", v, v)), 1e-9)
        t = v / s[:, None]
        nrm = np.stack([-t[:, 1], t[:, 0]], axis=1)  # right of the velocity, seen from above
        ax = np.einsum("ij,ij->i", t, a)
        ay = np.einsum("ij,ij->i", nrm, a)
        dax_dv = (a - ax[:, None] * t) / s[:, None]
        day_dv = np.stack([a[:, 1], -a[:, 0]], axis=1) / s[:, None] - (ay / s)[:, None] * t
        add_held((lim.ax_hi - ax) / A, -dax_dv / A, -t / A)
        add_held((ax - lim.ax_lo) / A, dax_dv / A, t / A)
        keep_right, keep_left = self.keep_lateral
        if keep_right:
            add_held((lim.ay_hi - ay) / A, -day_dv / A, -nrm / A)
        if keep_left:
            add_held((ay - lim.ay_lo) / A, day_dv / A, nrm / A)
        if hover0:
            ah2 = lim.hover_accel_mps2**2
            add(np.where(free, 1.0 - aa / ah2, 1.0), np.zeros((N, 2)), np.where(free[:, None], -2.0 * a / ah2, 0.0))

        c = v[:, 0] * a[:, 1] - v[:, 1] * a[:, 0]
        dc_dv = np.stack([a[:, 1], -a[:, 0]], axis=1)
        dc_da = np.stack([-v[:, 1], v[:, 0]], axis=1)
        # lateral acceleration between samples: along a zero-order-hold step v x a stays constant, so the body-y
        # acceleration there is (v x a) / |v(t)|; holding it (within the slack) keeps the flown path's turn
        # radius honest where the lateral box, not r_min, limits the turn
        for w, w_da in ((m, 0.5 * h), (v1, h)):
            sw = np.maximum(np.sqrt(np.einsum("ij,ij->i", w, w)), 1e-9)
            ayw = c / sw
            corr = (c / sw**3)[:, None] * w
            dayw_dv = dc_dv / sw[:, None] - corr
            dayw_da = dc_da / sw[:, None] - w_da * corr
            hi_w = lim.ay_hi * (1.0 + lim.between_slack)
            lo_w = lim.ay_lo * (1.0 + lim.between_slack)
            if keep_right:
                add_held((hi_w - ayw) / A, -dayw_dv / A, -dayw_da / A)
            if keep_left:
                add_held((ayw - lo_w) / A, dayw_dv / A, dayw_da / A)
        r = lim.r_min_m
        if r > 0.0:
            r_between = r / (1.0 + lim.between_slack)
            r_slowest = r / (1.0 + lim.slowest_slack)
            for w, w_da, rr_w, keep in (
                (v, 0.0, r, self.keep_curvature),
                (m, 0.5 * h, r_between, self.keep_curvature),
                (v1, h, r_between, self.keep_curvature),
                (wl, tau, r_slowest, (True, True)),
            ):
                wn2 = np.maximum(np.einsum("ij,ij->i", w, w), 1e-18)
                wn3 = wn2**1.5
                rho = rr_w * c / wn3
                common = (3.0 * rr_w * c / (wn3 * wn2))[:, None] * w
                drho_dv = rr_w * dc_dv / wn3[:, None] - common
                drho_da = rr_w * dc_da / wn3[:, None] - w_da * common
                if keep[0]:
                    add_held(1.0 - rho, -drho_dv, -drho_da)
                if keep[1]:
                    add_held(1.0 + rho, drho_dv, drho_da)
            if hover0:
                # a hover start's first step turns with curvature |c| / |v(t)|^3; above the hover speed (where
                # the check holds r_min) it is worst where the speed crosses it: hold it there, 3 % below
                w3 = (0.97 * lim.v_min_mps) ** 3
                rho0 = np.where(free, r * c / w3, 0.0)
                d0v, d0a = np.where(free[:, None], r * dc_dv / w3, 0.0), np.where(free[:, None], r * dc_da / w3, 0.0)
                add(1.0 - rho0, -d0v, -d0a)
                add(1.0 + rho0, d0v, d0a)

        g_steps = np.concatenate(G)
        F = len(G)
        gv = np.stack(dGv)  # (F, N, 2)
        ga = np.stack(dGa)
        # the step rows' Jacobian is built on demand, for the working set only (see jineq_rows)
        jac_pieces = (gv.reshape(F * N, 2), ga.reshape(F * N, 2))

        # terminal
        pN = self.p0 + N * h * self.v0 + np.einsum("j,jk->k", self.wp, a)
        vN = v_all[N]
        rr = pN - self.c
        R, vr = self.R, self.v_ref
        eq = np.array([(rr @ rr - R * R) / (2.0 * R), (rr @ vN) / (R * vr)])
        jeq = np.empty((2, N, 2))
        jeq[0] = (rr / R)[None, :] * self.wp[:, None]
        jeq[1] = (vN[None, :] * self.wp[:, None] + rr[None, :] * h) / (R * vr)
        cross = rr[0] * vN[1] - rr[1] * vN[0]
        d_cross_dr = np.array([vN[1], -vN[0]])
        d_cross_dv = np.array([-rr[1], rr[0]])
        orbit = (lim.ay_hi if self.dir > 0 else -lim.ay_lo) * R  # cw orbits turn right (body +y)
        g_term = np.array([self.dir * cross / (R * vr), 1.0 - (vN @ vN) / orbit])
        jterm = np.empty((2, N, 2))
        jterm[0] = self.dir * (d_cross_dr[None, :] * self.wp[:, None] + d_cross_dv[None, :] * h) / (R * vr)
        jterm[1] = np.broadcast_to(-2.0 * vN * h / orbit, (N, 2))

        ineq = np.concatenate([g_steps, g_term])
        jineq = (jac_pieces, self._pull_back(jterm))
        jeq2 = self._pull_back(jeq)

        # objective
        if self.cost == "speed":
            f_k = (
                h * np.einsum("ij,ij->i", v, v)
                + h * h * np.einsum("ij,ij->i", v, a)
                + h**3 / 3.0 * np.einsum("ij,ij->i", a, a)
            )
            df_dv = 2.0 * h * v + h * h * a
            df_da = h * h * v + 2.0 * h**3 / 3.0 * a
            scale = self.L_ref * self.v_ref
        else:
            sv = s
            sm = np.maximum(np.sqrt(q), 1e-9)
            s1 = np.maximum(np.sqrt(e), 1e-9)
            f_k = h / 6.0 * (sv + 4.0 * sm + s1)
            um, u1 = m / sm[:, None], v1 / s1[:, None]
            df_dv = h / 6.0 * (t + 4.0 * um + u1)
            df_da = h / 6.0 * (2.0 * h * um + h * u1)
            scale = self.L_ref
        f = float(np.sum(f_k)) / scale
        # gradient: df/da_j + h * sum_{k>j} df/dv_k
        rev = np.cumsum(df_dv[::-1], axis=0)[::-1]
        later = np.zeros_like(rev)
        later[:-1] = rev[1:]
        grad = self._pull_back((df_da + h * later) / scale)

        return f, grad, eq, jeq2, ineq, jineq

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
        blk = np.zeros((n, N, 2))
        at = np.arange(n)
        blk[at, k, :] = ga[step_rows] * (vr / h)
        later = k > 0
        blk[at[later], k[later] - 1, :] = (gv[step_rows[later]] - ga[step_rows[later]] / h) * vr
        out = np.empty((len(rows), 2 * N))
        out[:n] = blk.reshape(n, 2 * N)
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
