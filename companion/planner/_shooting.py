"""The shooting planner: the thesis' split optimiser, warm-started and certified by the analytic bound.

Outer search (thesis Section 3.4.3-3.4.4, Appendix D): a search over the final time ``t_f``. Each evaluation is
an inner solve over the controls at fixed ``t_f`` (:mod:`companion.planner._inner`). What the outer search looks
for depends on the cost:

* ``distance`` (the default): the least path length, ties broken by time: the *shortest* ``t_f`` whose inner
  optimum is as short as the best found (path length does not care about speed; the thesis' outer search
  minimises time among distance-optimal paths). It starts at the duration of the fastest flyable profile along
  the analytic shortest path, walks down while that stays feasible and up until it is, bisects the boundary,
  then probes a longer ``t_f`` in case flying slower allows a shorter path (turn radius limited by lateral
  acceleration at speed).
* ``time`` (s^0): the shortest feasible ``t_f`` at or below the distance plan's (so a time plan is never slower
  than the distance plan): a first probe at the fastest flyable profile's duration, then bisection to 1 %, each
  probe capped at 20 SLSQP iterations. Its gap is in flight time, against the length bound flown at the fastest
  speed profile (:func:`companion.planner._bound.min_time_s`).
* ``speed`` (s^2): golden-section search on ``t_f`` around the duration of the slowest profile (brake to v_min
  and hold it), which is where the thesis found this cost lands (Section 3.4.3.3).
* ``switching`` (Section 5.2): one of the three, picked by :mod:`companion.planner._switching`.

A vehicle that can hover (``v_min = 0``) is planned by the same search with the rules of
:mod:`companion.planner._hover` (speed floor at the hover speed, warm start from rest, a one-step plan when it is
already on the circle, the degenerate lower bound).

The solver works on limits shrunk by a small margin so that the returned plan satisfies the true limits
strictly; the plan is then checked independently (:mod:`companion.planner.check`) and is only called
``optimal`` or ``feasible`` if it passes.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from companion.dynamics import HOVER_SPEED_MPS, VehicleLimits
from companion.planner._bound import lower_bound_m, min_time_s
from companion.planner._budget import Budget
from companion.planner._fixed_path import FixedPathProfile, fixed_path_profile
from companion.planner._hover import (
    distance_to_circle_m,
    hover_bound_note,
    on_circle_samples,
    warm_heading_rad,
    warm_turn_radius_m,
)
from companion.planner._inner import InnerProblem, InnerResult, SolverLimits
from companion.planner._switching import choose_cost
from companion.planner._types import CostKind, Direction, OuterPoint, Plan, PlanSamples, Scenario
from companion.planner._validate import validate_scenario
from companion.planner._warmstart import fit_controls, sample_profile, speed_profile
from companion.planner.check import DEFAULT_CHECK, check_samples
from companion.planner.dubins import (
    DubinsPath,
    DubinsSegment,
    DubinsToCircle,
    SegmentKind,
    shortest_path_to_circle,
    shortest_path_to_circle_per_word,
)

FloatArray = NDArray[np.float64]

__all__ = [
    "DEFAULT_PLANNER_OPTIONS",
    "IN_FLIGHT_PLANNER_OPTIONS",
    "PlannerOptions",
    "plan_transfer",
    "plan_transfer_in_flight",
]


@dataclass(frozen=True, slots=True, kw_only=True)
class PlannerOptions:
    """Knobs of the shooting planner. The defaults are what the benchmarks and tests use."""

    max_step_s: float = 2.0  #: longest zero-order-hold step (the interface allows at most 2 s)
    min_steps: int = 12
    max_steps: int = 240
    margin: float = 3e-4  #: safety margin on every limit inside the solver: three times ``feas_tol``
    inner_max_iter: int = 40  #: a feasible inner solve converges in 2-30 iterations; an infeasible one runs to this
    #: SLSQP's accuracy: it stops when the scaled cost changes by less than this (1e-4 of the path length, a
    #: fiftieth of the 0.5 % certificate) and the constraints are violated by less than this in sum
    inner_ftol: float = 1e-4
    certify_rel: float = 5e-3  #: a distance plan this close to the lower bound ends the outer search
    tie_step_rel: float = 0.03  #: step down in t_f when breaking ties by time
    walk_step_rel: float = 0.1  #: step up in t_f while the cost curve falls (and half that down, see walk_down_steps)
    walk_down_steps: int = 6  #: steps down in t_f from the quickest feasible plan while the cost falls
    outer_iter_budget: int = 800  #: SLSQP iterations one plan may spend before it keeps the best it found
    time_budget_s: float | None = None  #: wall-clock time after which the outer search keeps its best (None: no limit)
    tie_max_iter: int = 15  #: iterations allowed to a tie-break probe (a quicker, equally short plan)
    feas_tol: float = 1e-4  #: scaled constraint violation accepted from the inner solve (``margin`` covers it)
    outer_rel_tol: float = 0.03  #: resolution of the outer search on t_f
    warm_radius_inflation: tuple[float, ...] = (1.0, 1.01, 1.05, 1.2)  #: warm-start turn radii (x r_turn) to try
    both_directions_within: float = 0.03  #: for "either", also solve the other direction if its bound is this close
    other_words_above: float = (
        0.02  #: a distance plan this far above the bound (and above a word) is also searched from that word
    )
    other_words_max: int = 1  #: ... at most this many, shortest first (see ``_other_words``)
    other_words_iter_budget: int = 60  #: SLSQP iterations of its own each such search may spend (a good word needs ~50)
    refine_below_steps: int = 24  #: an uncertified distance plan of fewer steps is solved again on a grid twice as fine
    refine_max_iter: int = 30  #: ... in one solve of at most this many iterations (those that help take 2-26)
    refine_max_gap: float = (
        0.03  #: ... if it is at most this far above the bound (a coarse grid costs a few %, not more)
    )
    #: the ``time`` plan's first solves: the quickest profile along the distance plan's path flown this much
    #: slower (the zero-order hold needs some slack at the limits), the next one only if the first fails
    time_profile_slack: tuple[float, ...] = (0.02, 0.05)
    time_probe_iter: int = 20  #: SLSQP iterations of one such first ``time`` solve (a feasible one takes 2-17)
    time_rel_tol: float = 0.01  #: then steps down in t_f of this much, each from the last optimum, ...
    time_steps_down: int = 4  #: ... at most this many, while each stays feasible ...
    time_step_iter: int = 6  #: ... in at most this many SLSQP iterations (those that succeed take 2-5)


DEFAULT_PLANNER_OPTIONS = PlannerOptions()
#: What the service plans with: the same search, but it keeps its best plan after 8 s of wall time, so a replan
#: in flight cannot stall for long (the service predicts the start state for the plan's expected latency).
IN_FLIGHT_PLANNER_OPTIONS = PlannerOptions(time_budget_s=8.0)


def _solver_limits(lim: VehicleLimits, margin: float) -> SolverLimits:
    """The limits shrunk by ``margin``: relative for speed and turn radius, and for the acceleration box a
    fraction of its largest bound (the solver's acceleration rows are scaled by it, so a row's tolerance is an
    absolute amount of acceleration, and a small bound of the box needs the same absolute margin as a large one)."""
    m = margin
    box = m * max(
        abs(lim.accel_body_x_mps2[0]), lim.accel_body_x_mps2[1], abs(lim.accel_body_y_mps2[0]), lim.accel_body_y_mps2[1]
    )
    return SolverLimits(
        # a vehicle that can hover is kept above the hover speed once it moves (it has no heading below it)
        v_min_mps=HOVER_SPEED_MPS * (1 + m) if lim.can_hover else lim.v_min_mps * (1 + m),
        v_max_mps=lim.v_max_mps * (1 - m),
        ax_lo=lim.accel_body_x_mps2[0] + box,
        ax_hi=lim.accel_body_x_mps2[1] - box,
        ay_lo=lim.accel_body_y_mps2[0] + box,
        ay_hi=lim.accel_body_y_mps2[1] - box,
        r_min_m=lim.r_min_m * (1 + m),
        a_lat_max_mps2=lim.accel_lat_max_mps2 * (1 - m),
        hover_accel_mps2=lim.hover_accel_mps2 * (1 - m) if lim.can_hover else 0.0,
    )


@dataclass(slots=True)
class _Candidate:
    direction: Direction
    result: InnerResult
    problem: InnerProblem
    feasible: bool
    outer: list[OuterPoint]
    refined_from_steps: int = 0  #: the step count of the plan this one refines (0: not a refinement)
    warm: DubinsToCircle | None = None  #: the analytic path its search was warm-started from


class _DirectionSearch:
    """Outer search over t_f for one arrival direction."""

    def __init__(
        self,
        scenario: Scenario,
        db: DubinsToCircle,
        cost: CostKind,
        options: PlannerOptions,
        *,
        lower_bound_m: float,
        budget: Budget | None = None,
    ) -> None:
        self.lower_bound_m = lower_bound_m
        self.db = db = _hover_warm_path(scenario, db)
        self.cost = cost
        self.opt = options
        self.lim = _solver_limits(scenario.limits, options.margin)
        self.p0 = scenario.start.position_ne
        self.v0 = scenario.start.velocity_ne
        self.c = scenario.circle.centre_ne
        self.R = scenario.circle.radius_m
        self.dir_sign = 1.0 if db.arrival_direction == "cw" else -1.0
        v0 = scenario.start.speed_mps
        self.fast = speed_profile(db.path, v0, self.lim, self.R, "fast")
        self.cruise = speed_profile(db.path, v0, self.lim, self.R, "cruise")
        # a vehicle that can hover has no slowest speed worth flying (its integral of v^2 falls without end as it
        # slows): its "slow" profile holds a quarter of v_max
        slow_mps = 0.25 * scenario.limits.v_max_mps if scenario.limits.can_hover else None
        self.slow = speed_profile(db.path, v0, self.lim, self.R, "slow", slow_mps=slow_mps)
        #: a hover start must pass the speed floor (the hover speed) by its first sample, so its steps must be at
        #: least floor / hover acceleration long: its final time is at least ``min_steps`` such steps (x 2.5: SLSQP
        #: struggles with steps that leave it less room)
        hover_start = self.lim.hover_accel_mps2 > 0 and v0 < self.lim.v_min_mps
        self.t_min_s = 2.5 * options.min_steps * self.lim.v_min_mps / self.lim.hover_accel_mps2 if hover_start else 0.0
        self.n_steps = 0
        self.outer: list[OuterPoint] = []
        #: the distance search's best final time before :meth:`_walk_down` and :meth:`_polish_minimum` moved it
        #: (a coarse grid's best need not be the fine grid's, so refinement tries both)
        self.unpolished_t_f: float | None = None
        self.results: dict[float, tuple[InnerResult, InnerProblem, bool]] = {}
        self.last_x: FloatArray | None = None
        self.budget = budget if budget is not None else Budget(options.outer_iter_budget)

    @property
    def exhausted(self) -> bool:
        """True once the outer search has spent its iteration budget (it then keeps the best it has)."""
        return self.budget.exhausted

    @property
    def deadline(self) -> float:
        return self.budget.deadline

    def _problem(self, t_f: float) -> InnerProblem:
        need = math.ceil(t_f / self.opt.max_step_s - 1e-9)
        if need > self.n_steps:
            self.n_steps = min(self.opt.max_steps, max(self.opt.min_steps, need))
            self.last_x = None
        return InnerProblem(
            p0_ne=self.p0,
            v0_ne=self.v0,
            centre_ne=self.c,
            radius_m=self.R,
            dir_sign=self.dir_sign,
            limits=self.lim,
            n_steps=self.n_steps,
            t_f_s=t_f,
            cost=self.cost,
            length_ref_m=max(self.db.length_m, 1.0),
        )

    def warm_x(self, prob: InnerProblem, profile: str) -> FloatArray:
        prof = {"fast": self.fast, "cruise": self.cruise, "slow": self.slow}[profile]
        pos, vel = sample_profile(self.db.path, prof, prob.T, prob.N)
        a = fit_controls(self.p0, self.v0, pos, vel, prob.T)
        return prob.variables(a)

    def evaluate(
        self,
        t_f: float,
        profile: str = "fast",
        *,
        max_iter: int | None = None,
        fresh: bool = False,
        x0: FloatArray | None = None,
    ) -> tuple[InnerResult, bool]:
        key = round(t_f, 9)
        if key in self.results:
            res, _, ok = self.results[key]
            return res, ok
        prob = self._problem(t_f)
        reuse = x0 is None and not fresh and self.last_x is not None and self.last_x.size == 2 * prob.N
        if x0 is None:
            x0 = self.last_x if reuse and self.last_x is not None else self.warm_x(prob, profile)
        iters = max_iter or self.opt.inner_max_iter
        res = prob.solve(
            x0, max_iter=iters, ftol=self.opt.inner_ftol, feas_tol=self.opt.feas_tol, deadline=self.deadline
        )
        self.budget.spend(res.n_iter)
        ok = prob.max_violation(res.x) <= self.opt.feas_tol
        if not ok and reuse and max_iter is None:  # the last optimum can mislead: retry from the profile, briefly
            res2 = prob.solve(
                self.warm_x(prob, profile),
                max_iter=max(10, iters // 2),
                ftol=self.opt.inner_ftol,
                feas_tol=self.opt.feas_tol,
                deadline=self.deadline,
            )
            self.budget.spend(res2.n_iter)
            ok2 = prob.max_violation(res2.x) <= self.opt.feas_tol
            if ok2 or not ok:
                res, ok = res2, ok2
        if ok:
            self.last_x = res.x
        self.results[key] = (res, prob, ok)
        self.outer.append(OuterPoint(t_f, res.cost, ok))
        return res, ok

    # ---- outer searches ---------------------------------------------------------------------------------------
    def _shortest_feasible(self, t_start: float, profile: str, *, infeasible_at: float | None = None) -> float | None:
        """Smallest feasible t_f near ``t_start`` to within ``outer_rel_tol`` (None if none found).

        ``infeasible_at``: a shorter final time already found infeasible, so the search need not look below it
        (an infeasible inner solve is the expensive kind: it runs to its iteration limit).
        """
        tol = self.opt.outer_rel_tol
        lo: float | None
        hi: float | None
        _, ok = self.evaluate(t_start, profile)
        if ok and infeasible_at is not None and infeasible_at < t_start:
            hi, lo = t_start, infeasible_at
        elif ok:
            hi, lo = t_start, None
            t = t_start
            for _ in range(3):
                t = t * (1 - 2 * tol)
                _, ok = self.evaluate(t, profile)
                if not ok:
                    lo = t
                    break
                hi = t
            if lo is None:
                return hi
        else:
            lo, hi = t_start, None
            for factor in (1.05, 1.2, 1.6):
                t = t_start * factor
                _, ok = self.evaluate(t, profile)
                if ok:
                    hi = t
                    break
                lo = t
            if hi is None:
                return None
        assert lo is not None and hi is not None
        return self._bisect(lo, hi, tol, profile)

    def _bisect(self, lo: float, hi: float, tol: float, profile: str = "fast", *, max_iter: int | None = None) -> float:
        """The feasibility boundary between an infeasible ``lo`` and a feasible ``hi``, to within ``tol * hi``
        (or as far as the budget allows); returns the feasible end."""
        while hi - lo > tol * hi and not self.exhausted:
            mid = 0.5 * (lo + hi)
            _, ok = self.evaluate(mid, profile, max_iter=max_iter)
            if ok:
                hi = mid
            else:
                lo = mid
        return hi

    def search_distance(self) -> float | None:
        """Least length, ties broken by time, using the analytic bound to stop early.

        A plan within ``certify_rel`` of the lower bound cannot be improved by more than that by any final time,
        so the search then only looks for a quicker final time that stays certified (the tie-break). Otherwise
        the cost curve J*(t_f) is falling with t_f (the zero-order-hold path turns wider while it accelerates),
        and the search walks up it and fits a parabola through the best three points.
        """
        certified = self.lower_bound_m * (1 + self.opt.certify_rel)
        t0 = max(self.cruise.duration_s, self.t_min_s)
        res, ok = self.evaluate(t0, "cruise")
        if not ok:
            t_feas = self._shortest_feasible(t0 * 1.03, "cruise", infeasible_at=t0)
            if t_feas is None:
                return None
            t0 = t_feas
            res = self.results[round(t0, 9)][0]
        if res.cost <= certified:
            # ties broken by time: one quicker final time, kept if it stays certified. (Accelerating through a
            # turn widens a zero-order-hold path, so quicker plans than the cruise profile are rarely as short.)
            t_try = t0 * (1 - self.opt.tie_step_rel)
            if self.fast.duration_s > t_try:  # not even the fastest profile along the path is that much quicker
                return t0
            r2, ok2 = self.evaluate(t_try, max_iter=self.opt.tie_max_iter)
            return t_try if ok2 and r2.cost <= certified else t0
        step = 1.0 + self.opt.walk_step_rel
        pts = [(t0, res.cost)]
        t = t0
        for _ in range(8):
            if self.exhausted:
                break
            t *= step
            r2, ok2 = self.evaluate(t)
            if not ok2:
                break
            pts.append((t, r2.cost))
            if r2.cost <= certified or r2.cost >= pts[-2][1] * (1 - 2e-4):
                break
        if min(c for _, c in pts) > certified:
            self.unpolished_t_f = min(pts, key=lambda p: p[1])[0]
            self._walk_down(certified)
            self._polish_minimum(certified)
        best = min(p.cost for p in self.outer if p.feasible)
        ties = [p.t_f_s for p in self.outer if p.feasible and p.cost <= best * (1 + 2e-4)]
        return min(ties)

    def _walk_down(self, certified: float) -> None:
        """Walk down in t_f from the quickest feasible final time while the cost falls.

        A start faster than v_min must brake into its first turn, and there a quicker plan (braking less and
        turning sooner) can be the shorter one, while the analytic warm start (turning at the v_min radius from
        the first metre) is too tight to fly and its solves at those final times come out infeasible. Each step
        starts from the previous step's optimum instead, which is feasible and close.
        """
        feasible = [p for p in self.outer if p.feasible]
        quickest = min(feasible, key=lambda p: p.t_f_s)
        best = min(feasible, key=lambda p: p.cost)
        if best is not quickest or best.cost <= certified:
            return
        t, cost = quickest.t_f_s, quickest.cost
        accel = self.results[round(t, 9)][0].accel_ne
        for _ in range(self.opt.walk_down_steps):
            t_next = t * (1 - self.opt.walk_step_rel / 2)
            if self.exhausted:
                return
            prob = self._problem(t_next)
            if len(accel) != prob.N and self.opt.refine_below_steps <= prob.N:
                return  # retimed onto a finer grid, a long plan's walk costs more than it finds
            res, ok = self.evaluate(t_next, x0=prob.variables(self._retimed(accel, t, prob)))
            if not ok or res.cost >= cost * (1 - 2e-4):
                return
            t, cost, accel = t_next, res.cost, res.accel_ne

    def _retimed(self, accel_ne: FloatArray, t_f_s: float, prob: InnerProblem) -> FloatArray:
        """Controls (N', 2) for ``prob``'s grid that fly ``accel_ne``'s velocity profile (on ``t_f_s``) at the
        same fractions of the final time. The quickest point may have been solved on a coarser grid than the
        one the walk up left behind, so the step counts can differ."""
        n_old = len(accel_ne)
        v_old = self.v0 + np.vstack([np.zeros(2), np.cumsum(accel_ne * (t_f_s / n_old), axis=0)])
        tau_old = np.linspace(0.0, 1.0, n_old + 1)
        tau_new = np.linspace(0.0, 1.0, prob.N + 1)
        v_new = np.stack([np.interp(tau_new, tau_old, v_old[:, i]) for i in range(2)], axis=1)
        return np.diff(v_new, axis=0) / (prob.T / prob.N)

    def _polish_minimum(self, certified: float) -> None:
        """Locate the minimum of J*(t_f) between the final times sampled so far.

        A parabola through the best point and its neighbours; or, where the best is the quickest feasible plan,
        first a golden-section probe towards the next one: J* need not fall steadily on either side of it (in a
        long turn a slightly slower plan can hold v_min all the way where a quicker one must speed up midway).
        """
        for _ in range(3):
            if self.exhausted:
                return
            pts = sorted({p.t_f_s: p.cost for p in self.outer if p.feasible}.items())
            i = min(range(len(pts)), key=lambda k: pts[k][1])
            if pts[i][1] <= certified:
                return
            if 0 < i < len(pts) - 1:
                (t1, j1), (t2, j2), (t3, j3) = pts[i - 1], pts[i], pts[i + 1]
                den = (t2 - t1) * (j2 - j3) - (t2 - t3) * (j2 - j1)
                if abs(den) > 1e-12:
                    tv = t2 - 0.5 * ((t2 - t1) ** 2 * (j2 - j3) - (t2 - t3) ** 2 * (j2 - j1)) / den
                    if t1 < tv < t3 and abs(tv - t2) > 1e-3 * t2:
                        self.evaluate(tv)
                return
            if i != 0 or len(pts) < 2:
                return
            (t1, j1), (t2, _) = pts[0], pts[1]
            res, ok = self.evaluate(t1 + 0.382 * (t2 - t1))
            if not ok or res.cost >= j1:
                return

    def search_time(self, profile: FixedPathProfile, shortest: _Candidate) -> list[float]:
        """Final times of feasible plans quicker than ``shortest`` (the distance plan), quickest last.

        The first solve flies ``profile`` (the quickest profile along the distance plan's path,
        :mod:`companion.planner._fixed_path`) ``time_profile_slack`` slower, and if that fails with more slack.
        From the first feasible plan (or, when none is, from the distance plan itself) it steps down in t_f by
        ``time_rel_tol`` while the plans stay feasible, each from the last optimum in at most ``time_step_iter``
        iterations. Every decision counts iterations, never wall time, so the plan does not depend on the load.
        """
        opt = self.opt
        t_upper = shortest.result.t_f_s
        found: list[float] = []
        for slack in opt.time_profile_slack:
            t_f = profile.duration_s * (1 + slack)
            if t_f >= t_upper * (1 - opt.time_rel_tol) or self.exhausted:
                break
            prob = self._problem(t_f)
            pos, vel = profile.sample(t_f, prob.N)
            x0 = prob.variables(fit_controls(self.p0, self.v0, pos, vel, t_f))
            _, ok = self.evaluate(t_f, max_iter=opt.time_probe_iter, x0=x0)
            if ok:
                found.append(t_f)
                break
        t_f = found[-1] if found else t_upper
        if not found:  # step down from the distance plan, its controls retimed onto this search's grid
            prob = self._problem(t_upper * (1 - opt.time_rel_tol))
            self.last_x = prob.variables(self._retimed(shortest.result.accel_ne, t_upper, prob))
        for _ in range(opt.time_steps_down):
            if self.exhausted:
                break
            t_f *= 1 - opt.time_rel_tol
            _, ok = self.evaluate(t_f, max_iter=opt.time_step_iter)  # from the last optimum (same grid)
            if not ok:
                break
            found.append(t_f)
        return found

    def search_speed(self) -> float | None:
        t0 = max(self.slow.duration_s, self.t_min_s)
        t_feas = self._shortest_feasible(t0, "slow")
        if t_feas is None:
            return None
        lo = max(t_feas, t0 * 0.9)
        return _golden(lambda t: self._cost_or_inf(t, "slow"), lo, max(t0, lo) * 1.15, rel_tol=self.opt.outer_rel_tol)

    def _cost_or_inf(self, t_f: float, profile: str = "fast") -> float:
        res, ok = self.evaluate(t_f, profile)
        return res.cost if ok else math.inf

    def candidate(self, t_f: float | None) -> _Candidate | None:
        if t_f is None:
            return None
        res, prob, ok = self.results[round(t_f, 9)]
        return _Candidate(self.db.arrival_direction, res, prob, ok, list(self.outer), warm=self.db)


def _hover_warm_path(scenario: Scenario, db: DubinsToCircle) -> DubinsToCircle:
    """``db``, or for a hover start that is already nearly a tangent pose, an arc along the circle instead.

    From rest the warm start's controls follow the analytic path; a path of nearly no length gives the solver no
    motion to start from (zero speed, where the length's gradient is undefined). The vehicle must get moving,
    so the warm start flies an eighth of the circle."""
    lim = scenario.limits
    if not lim.can_hover or scenario.start.speed_mps >= HOVER_SPEED_MPS:
        return db
    if db.length_m >= 1.0:
        return db
    length_m = 0.25 * math.pi * scenario.circle.radius_m  # an eighth of the circle
    kind: SegmentKind = "R" if db.arrival_direction == "cw" else "L"
    p = db.path
    arc = DubinsPath(p.start_ne, p.start_heading_rad, scenario.circle.radius_m, (DubinsSegment(kind, length_m),))
    return DubinsToCircle(path=arc, arrival_direction=db.arrival_direction, arrival_angle_rad=db.arrival_angle_rad)


def _distance_search(search: _DirectionSearch) -> tuple[float | None, list[_Candidate]]:
    """One direction's distance search: its best t_f and its plans (that one and, if the walk moved it, the best
    before: refinement tries both). The ``time`` cost runs it too, and then searches below its t_f."""
    t_f = search.search_distance()
    found = (search.candidate(t) for t in dict.fromkeys([t_f, search.unpolished_t_f]))
    return t_f, [c for c in found if c is not None and c.feasible]


def _other_words(
    scenario: Scenario,
    directions: list[str],
    options: PlannerOptions,
    cost: CostKind,
    lower_bound_m: float,
    shortest: list[_Candidate],
    searched: list[DubinsToCircle],
    budget: Budget,
) -> tuple[list[_Candidate], list[tuple[_DirectionSearch, float]]]:
    """Searches warm-started from other Dubins words, when the shortest plan is far above the bound.

    The shortest word can be one the vehicle cannot fly: it starts too fast to turn at the v_min radius, and its
    plan ends up far longer than the bound. Another word, a little longer on paper, may then be the shortest
    flyable shape (random-3-106: the LRL bound is 1198 m, its plan 1393 m; the RSL word is 1204 m and its plan
    1219 m). Words are tried shortest first, only those that first turn the other way from the words already
    searched (the first turn is what a fast start cannot fly) and are ``other_words_above`` shorter than the
    shortest plan so far, at most ``other_words_max`` of them, each with ``other_words_iter_budget`` SLSQP
    iterations of its own (on top of the shared budget, so that the ``time`` cost, whose searches spend more,
    searches the same words as ``distance``). Returns the distance searches' plans, and each search with its
    best t_f (the ``time`` cost searches below it).
    """
    best = min(c.result.cost for c in shortest)  # path length, m (the inner cost of distance and time)
    if best <= lower_bound_m * (1 + options.other_words_above):
        return [], []
    s0, circle = scenario.start, scenario.circle
    asked = "either" if len(directions) == 2 else directions[0]
    radius = warm_turn_radius_m(scenario.limits, circle.radius_m)
    heading = warm_heading_rad(scenario, directions, radius)  # type: ignore[arg-type]
    words = shortest_path_to_circle_per_word(s0.position_ne, heading, circle.centre_ne, circle.radius_m, asked, radius)  # type: ignore[arg-type]
    first_turns = {_first_turn(db) for db in searched}
    out_shortest: list[_Candidate] = []
    out_searches: list[tuple[_DirectionSearch, float]] = []
    tried = 0
    for db in words:
        if tried >= options.other_words_max or budget.past_deadline:
            break
        if db.length_m >= best * (1 - options.other_words_above) or _first_turn(db) in first_turns:
            continue
        tried += 1
        first_turns.add(_first_turn(db))
        own = budget.own(options.other_words_iter_budget)  # a speculative search: it may not spend much
        search = _DirectionSearch(scenario, db, cost, options, lower_bound_m=lower_bound_m, budget=own)
        t_f, found = _distance_search(search)
        budget.spend(options.other_words_iter_budget - own.iterations)
        out_shortest += found
        if t_f is not None and found:
            out_searches.append((search, t_f))
            best = min(best, min(c.result.cost for c in found))
        if best <= lower_bound_m * (1 + options.other_words_above):
            break
    return out_shortest, out_searches


def _time_plans(
    scenario: Scenario,
    options: PlannerOptions,
    lower_bound_m: float,
    shortest: list[_Candidate],
    budget: Budget,
) -> list[_Candidate]:
    """The ``time`` cost's plans: from the distance plan along which the quickest speed profile is quickest
    (:mod:`companion.planner._fixed_path`), a search below its final time (:meth:`_DirectionSearch.search_time`)."""
    if not shortest or budget.exhausted:
        return []
    lim = _solver_limits(scenario.limits, options.margin)
    profiles = [
        (fixed_path_profile(_samples(c, scenario), lim, scenario.circle.radius_m, c.direction), c) for c in shortest
    ]
    profile, base = min(profiles, key=lambda pc: (pc[0].duration_s, pc[1].result.t_f_s))
    assert base.warm is not None
    search = _DirectionSearch(scenario, base.warm, "time", options, lower_bound_m=lower_bound_m, budget=budget)
    found = (search.candidate(t) for t in search.search_time(profile, base))
    return [c for c in found if c is not None and c.feasible]


def _first_turn(db: DubinsToCircle) -> str:
    """``L`` or ``R``: the way the path first turns, ignoring segments shorter than a metre ('' if it never turns)."""
    return next((seg.kind for seg in db.path.segments if seg.kind != "S" and seg.length_m > 1.0), "")


def _refined(
    candidates: list[_Candidate],
    scenario: Scenario,
    options: PlannerOptions,
    lower_bound_m: float,
    budget: Budget,
) -> _Candidate | None:
    """The best distance candidates solved again on a grid twice as fine, if short, uncertified and close.

    A short transfer has few steps of up to 2 s, and a zero-order hold that coarse cannot follow the shortest
    path closely (an arc flown as a few chords, each keeping the curvature limit between samples). If such a
    plan is not certified but within ``refine_max_gap`` of the bound (more is not the grid's doing), one inner
    solve on the finer grid improves it (:func:`_split_and_polish`). The two best candidates are refined: the
    coarse grid's best final time need not be the fine grid's.
    """
    best_fine: _Candidate | None = None
    for cand in sorted(candidates, key=lambda c: c.result.cost)[:2]:
        n = cand.problem.N
        gap = cand.result.cost / lower_bound_m - 1.0 if lower_bound_m > 0 else 0.0
        if not (options.certify_rel < gap <= options.refine_max_gap and n < options.refine_below_steps):
            continue
        if budget.exhausted:
            break
        fine = _split_and_polish(cand, scenario, options, lower_bound_m, budget)
        if (
            fine is not None
            and fine.result.cost < cand.result.cost
            and (best_fine is None or fine.result.cost < best_fine.result.cost)
        ):
            best_fine = fine
    return best_fine


def _split_and_polish(
    cand: _Candidate,
    scenario: Scenario,
    options: PlannerOptions,
    lower_bound_m: float,
    budget: Budget,
) -> _Candidate | None:
    """``cand`` on a grid twice as fine at the same final time: one inner solve from its controls, each step split
    in two. The split controls fly exactly the same path, so the solve starts from a plan that is feasible but
    for the new samples (whose limits were held within the 0.25 % between-sample allowance) and only has to
    polish it. None if that solve is not feasible."""
    n = cand.problem.N
    lim = scenario.limits
    s0 = scenario.start
    radius = warm_turn_radius_m(lim, scenario.circle.radius_m)
    heading = warm_heading_rad(scenario, [cand.direction], radius)
    db = shortest_path_to_circle(
        s0.position_ne, heading, scenario.circle.centre_ne, scenario.circle.radius_m, cand.direction, radius
    )
    fine_opts = replace(options, min_steps=2 * n, max_steps=max(options.max_steps, 2 * n))
    search = _DirectionSearch(scenario, db, cand.problem.cost, fine_opts, lower_bound_m=lower_bound_m, budget=budget)  # type: ignore[arg-type]
    t_f = cand.problem.T
    prob = search._problem(t_f)
    if 2 * n != prob.N:
        return None
    x0 = prob.variables(np.repeat(cand.result.accel_ne, 2, axis=0))
    _res, ok = search.evaluate(t_f, x0=x0, max_iter=options.refine_max_iter)
    if not ok:
        return None
    fine = search.candidate(t_f)
    assert fine is not None
    fine.outer = list(cand.outer) + fine.outer
    fine.refined_from_steps = n
    return fine


def _dominated(best: _Candidate, db: DubinsToCircle, scenario: Scenario, cost: CostKind) -> bool:
    """True when no plan arriving along ``db``'s direction can beat ``best`` (``db.length_m`` bounds its length)."""
    lim = scenario.limits
    if lim.can_hover and cost in ("distance", "time"):
        return False  # its warm paths' lengths bound nothing (see companion.planner._hover)
    if cost == "distance":
        return best.result.cost <= db.length_m
    if cost == "time":
        return best.result.t_f_s <= db.length_m / lim.v_max_mps
    return best.result.cost <= lim.v_min_mps * db.length_m  # integral of v^2 >= v_min * length


def _golden(f: Callable[[float], float], lo: float, hi: float, *, rel_tol: float) -> float:
    g = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo, hi
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    best = min((f(lo), lo), (fc, c), (fd, d))
    while b - a > rel_tol * b:
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
            best = min(best, (fc, c))
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
            best = min(best, (fd, d))
    return best[1]


def _samples(cand: _Candidate, scenario: Scenario) -> PlanSamples:
    prob = cand.problem
    a = cand.result.accel_ne
    p, v = prob.states(a)
    t = np.linspace(0.0, prob.T, prob.N + 1)
    # last entry: the centripetal acceleration that keeps the vehicle on the circle at its arrival speed
    r = p[-1] - prob.c
    speed2 = float(v[-1] @ v[-1])
    a_last = -r / float(np.hypot(*r)) * speed2 / prob.R
    return PlanSamples.from_arrays(t, p, v, np.vstack([a, a_last]))


def path_length_m(samples: PlanSamples) -> float:
    """Length of the zero-order-hold path through ``samples`` (Simpson's rule per step; exact to ~1e-7)."""
    t = samples.t_s
    h = np.diff(t)[:, None]
    v = samples.velocity_ne[:-1]
    a = samples.accel_ne[:-1]
    s0 = np.hypot(*v.T)
    sm = np.hypot(*(v + 0.5 * h * a).T)
    s1 = np.hypot(*(v + h * a).T)
    return float(np.sum(h[:, 0] / 6.0 * (s0 + 4 * sm + s1)))


def speed_squared_integral(samples: PlanSamples) -> float:
    h = np.diff(samples.t_s)
    v = samples.velocity_ne[:-1]
    a = samples.accel_ne[:-1]
    return float(
        np.sum(
            h * np.einsum("ij,ij->i", v, v)
            + h * h * np.einsum("ij,ij->i", v, a)
            + h**3 / 3 * np.einsum("ij,ij->i", a, a)
        )
    )


def plan_transfer(scenario: Scenario, *, options: PlannerOptions = DEFAULT_PLANNER_OPTIONS) -> Plan:
    """Plan the optimal transfer from ``scenario.start`` onto ``scenario.circle``.

    Parameters
    ----------
    scenario : Scenario
        Start state, target circle, vehicle limits and cost (local NED, m, m/s, m/s^2).
    options : PlannerOptions, optional

    Returns
    -------
    Plan
        ``status`` ``"optimal"`` (the solver converged and the plan passed the independent check),
        ``"feasible"`` (passed the check, solver stopped early) or ``"infeasible"`` (with the reason). Distance
        plans carry ``lower_bound_m`` (the analytic shortest path to the circle) and ``gap`` =
        ``length_m / lower_bound_m - 1``.

    Raises
    ------
    ScenarioError
        If the scenario is malformed or outside the limits (names the field and the limit).
    """
    t0 = time.perf_counter()
    validate_scenario(scenario)
    return _plan(scenario, options, t0)


def _plan(scenario: Scenario, options: PlannerOptions, t0: float) -> Plan:
    """:func:`plan_transfer` after validation; ``t0`` is when the plan was asked for (its solve time counts from it)."""
    cost, why = choose_cost(scenario)
    lim = scenario.limits
    circle = scenario.circle
    turn_r = warm_turn_radius_m(lim, circle.radius_m)
    s0 = scenario.start
    # an orbit can only be held in a direction whose own turn radius fits the circle (asymmetric lateral box)
    holdable = [d for d in ("cw", "ccw") if circle.radius_m >= lim.turn_radius_for_m(d) * (1 - 1e-9)]
    asked = ["cw", "ccw"] if circle.direction == "either" else [circle.direction]
    directions = [d for d in asked if d in holdable]
    if not directions:
        return Plan(
            id=scenario.id,
            status="infeasible",
            cost_kind=cost,
            solve_time_ms=(time.perf_counter() - t0) * 1e3,
            message=(
                f"circle.radius_m {circle.radius_m:g} m is tighter than the vehicle can turn {circle.direction} "
                f"({lim.turn_radius_for_m(asked[0]):g} m with its lateral box): it could not hold the orbit"
            ),
        )

    if lim.can_hover:
        on_circle = _on_circle_plan(scenario, directions, cost, why, t0)  # type: ignore[arg-type]
        if on_circle is not None:
            return on_circle
    heading = warm_heading_rad(scenario, directions, turn_r)  # type: ignore[arg-type]

    def warm_paths(radius_m: float) -> list[DubinsToCircle]:
        if len(directions) == 1:
            return [
                shortest_path_to_circle(
                    s0.position_ne,
                    heading,
                    circle.centre_ne,
                    circle.radius_m,
                    directions[0],  # type: ignore[arg-type]
                    radius_m,
                )
            ]
        both = sorted(
            (
                shortest_path_to_circle(s0.position_ne, heading, circle.centre_ne, circle.radius_m, d, radius_m)
                for d in ("cw", "ccw")
            ),
            key=lambda d: d.length_m,
        )
        if both[1].length_m <= both[0].length_m * (1 + options.both_directions_within) + 1.0:
            return both
        return both[:1]

    bounds = warm_paths(turn_r)
    lower_bound = lower_bound_m(scenario, directions)  # type: ignore[arg-type]

    candidates: list[_Candidate] = []  # plans for ``cost``
    distance_candidates: list[_Candidate] = []  # the distance searches' plans (``distance`` and ``time`` costs)
    # SLSQP iterations and wall-clock time this plan may spend, shared by every search
    budget = Budget(
        options.outer_iter_budget, t0 + options.time_budget_s if options.time_budget_s is not None else math.inf
    )
    # A zero-order-hold path cannot follow an arc of exactly the minimum radius while keeping speed and curvature
    # between samples, so where the analytic path only just touches the circle its discrete twin misses it. If
    # no final time is feasible, warm-start again from the analytic path for a slightly wider turn radius.
    searches: list[tuple[_DirectionSearch, float]] = []  # the distance searches and their t_f, for ``time``
    for inflate in options.warm_radius_inflation:
        paths = bounds if inflate == 1.0 else warm_paths(turn_r * inflate)
        for db in paths:
            found_so_far = candidates or distance_candidates
            if found_so_far and _dominated(found_so_far[0], db, scenario, cost):
                continue
            if budget.exhausted:
                break
            search = _DirectionSearch(scenario, db, cost, options, lower_bound_m=lower_bound, budget=budget)
            if cost == "speed":
                cand = search.candidate(search.search_speed())
                if cand is not None and cand.feasible:
                    candidates.append(cand)
                continue
            t_f, shortest = _distance_search(search)
            distance_candidates += shortest
            if t_f is not None and shortest:
                searches.append((search, t_f))
        if candidates or distance_candidates:
            break
    if distance_candidates:
        shortest, more = _other_words(
            scenario, directions, options, cost, lower_bound, distance_candidates, bounds, budget
        )
        distance_candidates += shortest
        searches += more
    if cost == "distance":
        candidates = list(distance_candidates)
        if candidates and not budget.exhausted:
            fine = _refined(candidates, scenario, options, lower_bound, budget)
            if fine is not None:
                candidates.append(fine)
    elif cost == "time":
        # the distance plans are candidates too, so the quickest plan is never slower than the shortest one
        candidates = _time_plans(scenario, options, lower_bound, distance_candidates, budget) + distance_candidates

    def elapsed_ms() -> float:
        return (time.perf_counter() - t0) * 1e3

    if not candidates:
        return Plan(
            id=scenario.id,
            status="infeasible",
            cost_kind=cost,
            lower_bound_m=lower_bound,
            solve_time_ms=elapsed_ms(),
            message=(
                "no feasible transfer found within the solver's iteration or time budget"
                if budget.exhausted
                else "no transfer satisfies the limits: the shooting solve found no feasible final time"
            )
            + (f" ({why})" if why else ""),
        )

    built = []
    for cand in candidates:
        samples = _samples(cand, scenario)
        problems = check_samples(samples, scenario)
        length = path_length_m(samples)
        duration = float(samples.t_s[-1])
        built.append((cand, samples, problems, length, duration))
    sound = [b for b in built if not b[2]]
    if not sound:
        return Plan(
            id=scenario.id,
            status="infeasible",
            cost_kind=cost,
            lower_bound_m=lower_bound,
            solve_time_ms=elapsed_ms(),
            message="the solver's best plan failed the independent check: " + "; ".join(built[0][2]),
        )

    def key(b: tuple[_Candidate, PlanSamples, list[str], float, float]) -> tuple[float, float]:
        _, smp, _, length, duration = b
        if cost == "distance":
            return (round(length, 1), duration)
        if cost == "time":
            return (duration, length)
        return (speed_squared_integral(smp), duration)

    cand, samples, _, length, duration = min(sound, key=key)
    certified = cost == "distance" and length <= lower_bound * (1 + options.certify_rel)
    value = {"distance": length, "time": duration, "speed": speed_squared_integral(samples)}[cost]
    gap = length / lower_bound - 1.0 if lower_bound > 0 else 0.0
    # the least flight time: the length bound flown at the fastest speed profile (companion.planner._bound)
    lower_s = min_time_s(lower_bound, s0.speed_mps, lim.v_max_mps, lim.accel_body_x_mps2[1])
    message = f"{cost} plan, {cand.result.n_iter} SLSQP iterations at the chosen t_f"
    if cost == "time":
        gap = duration / lower_s - 1.0 if lower_s > 0 else 0.0  # a time plan's gap is in flight time
        message += (
            f", flight time {duration:.1f} s, {100 * gap:.1f}% above the least possible {lower_s:.1f} s (the length "
            "bound flown at the fastest speed profile; loose where the path must turn, which caps the speed)"
        )
    if certified:
        message += f", certified within {100 * gap:.2f}% of the shortest possible path"
        message += hover_bound_note(scenario, tight=True) if lim.can_hover else ""
    elif cost == "distance":
        message += f", {100 * gap:.2f}% above the lower bound"
        message += hover_bound_note(scenario, tight=False) if lim.can_hover else _why_not_tight(scenario, turn_r)
    if cand.refined_from_steps:
        message += f"; on a grid of {cand.problem.N} steps (refined from {cand.refined_from_steps})"
    if why:
        message = f"{message}; {why}"
    return Plan(
        id=scenario.id,
        status="optimal" if (cand.result.success or certified) else "feasible",
        cost_kind=cost,
        cost=value,
        length_m=length,
        duration_s=duration,
        lower_bound_m=lower_bound,
        lower_bound_s=lower_s,
        gap=gap,
        arrival_direction=cand.direction,
        solve_time_ms=elapsed_ms(),
        message=message,
        samples=samples,
        planner="shooting",
        outer_search=tuple(sorted(cand.outer, key=lambda p: p.t_f_s)),
    )


def _on_circle_plan(
    scenario: Scenario, directions: list[Direction], cost: CostKind, why: str, t0: float
) -> Plan | None:
    """The one-step plan of a hover start already on the circle (:func:`companion.planner._hover.on_circle_samples`),
    if it passes the independent check; None otherwise (the shooting solve then plans it)."""
    for direction in directions:
        samples = on_circle_samples(scenario, direction, tangent_tol_rad=math.radians(DEFAULT_CHECK.tangent_tol_deg))
        if samples is None or check_samples(samples, scenario):
            continue
        length = path_length_m(samples)
        duration = float(samples.t_s[-1])
        value = {"distance": length, "time": duration, "speed": speed_squared_integral(samples)}[cost]
        bound = distance_to_circle_m(scenario)
        message = f"{cost} plan: already on the circle in a hover, one step of {duration:.2f} s gets it moving along it"
        return Plan(
            id=scenario.id,
            status="optimal",
            cost_kind=cost,
            cost=value,
            length_m=length,
            duration_s=duration,
            lower_bound_m=bound,
            gap=length / bound - 1.0 if bound > 0 else 0.0,
            arrival_direction=direction,
            solve_time_ms=(time.perf_counter() - t0) * 1e3,
            message=message + hover_bound_note(scenario, tight=True) + (f"; {why}" if why else ""),
            samples=samples,
            planner="shooting",
        )
    return None


def _why_not_tight(scenario: Scenario, bound_turn_r_m: float) -> str:
    """Why the lower bound may be loose for this scenario ('' if no reason is known).

    The bound turns at ``bound_turn_r_m`` both ways from the first metre. A lateral box tighter on one side
    keeps the vehicle from turning that tightly that way even at v_min, and a start faster than v_min keeps it
    from turning that tightly until it has braked.
    """
    lim, v0 = scenario.limits, scenario.start.speed_mps
    ay_lo, ay_hi = lim.accel_body_y_mps2

    def radii(speed_mps: float) -> tuple[float, float]:  # (right = cw = body +y, left)
        return max(lim.r_min_m, speed_mps**2 / ay_hi), max(lim.r_min_m, speed_mps**2 / -ay_lo)

    loose = bound_turn_r_m * (1 + 1e-3)
    reasons = []
    right_m, left_m = radii(lim.v_min_mps)
    if max(right_m, left_m) > loose:
        reasons.append(
            f"the lateral box lets the vehicle turn no tighter than {right_m:.0f} m to the right and {left_m:.0f} m"
            " to the left even at v_min"
        )
    right_m, left_m = radii(v0)
    if max(right_m, left_m) > loose and v0 > lim.v_min_mps * (1 + 1e-3):
        reasons.append(
            f"at its start speed, {v0:.1f} m/s, it turns no tighter than {right_m:.0f} m to the right and"
            f" {left_m:.0f} m to the left until it has braked"
        )
    if not reasons:
        return ""
    return f" ({'; and '.join(reasons)}; the bound turns at {bound_turn_r_m:.0f} m both ways from the start, so it is not tight here)"


def plan_transfer_in_flight(scenario: Scenario) -> Plan:
    """:func:`plan_transfer` with :data:`IN_FLIGHT_PLANNER_OPTIONS` (an 8 s wall-clock budget)."""
    return plan_transfer(scenario, options=IN_FLIGHT_PLANNER_OPTIONS)
