"""One arrival direction's outer search over the final time, and the plans it keeps (the shooting planner's core).

Outer search (thesis Section 3.4.3-3.4.4, Appendix D): a search over the final time ``t_f``. Each evaluation is
an inner solve over the controls at fixed ``t_f`` (:mod:`companion.planner._inner`). What the outer search looks
for depends on the cost:

* ``distance`` (the default): the least path length, ties broken by time: the *shortest* ``t_f`` whose inner
  optimum is as short as the best found (path length does not care about speed; the thesis' outer search
  minimises time among distance-optimal paths). It starts at the duration of the fastest flyable profile along
  the analytic shortest path, walks down while that stays feasible and up until it is, bisects the boundary,
  then probes a longer ``t_f`` in case flying slower allows a shorter path (turn radius limited by lateral
  acceleration at speed).
* ``time`` (s^0): after the distance search, feasible final times below the distance plan's (so a time plan is
  never slower than the distance plan): a first solve warm-started from the quickest speed profile along the
  distance plan's own path (:mod:`companion.planner._fixed_path`), then steps of 1 % down from the last optimum
  while feasible, each on an iteration cap, never to a final time already found infeasible nor to within
  0.15 % of the least possible flight time (:meth:`DirectionSearch.search_time`). Its gap is in flight time,
  against the length bound flown at the fastest speed profile (:func:`companion.planner._bound.min_time_s`).
* ``speed`` (s^2): a few warm-started probes round the duration of the slowest profile (brake to v_min and hold
  it), where the cost curve has its kink and the thesis found this cost lands (Section 3.4.3.3):
  :mod:`companion.planner._speed`.
* ``switching`` (Section 5.2): one of the three, picked by :mod:`companion.planner._switching`.

Which of these runs, and what happens before and after, is the cost's strategy (:mod:`companion.planner._strategy`).

A vehicle that can hover (``v_min = 0``) is planned by the same search with the rules of
:mod:`companion.planner._hover` (speed floor at the hover speed, warm start from rest, a one-step plan when it is
already on the circle, the degenerate lower bound).

The solver works on limits shrunk by a small margin so that the returned plan satisfies the true limits
strictly; the plan is then checked independently (:mod:`companion.planner.check`) and is only called
``optimal`` or ``feasible`` if it passes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from companion.dynamics import HOVER_SPEED_MPS, VehicleLimits
from companion.planner._budget import Budget
from companion.planner._fixed_path import FixedPathProfile, fixed_path_profile
from companion.planner._hover import solver_turn_radius_m
from companion.planner._inner import InnerProblem, InnerResult, SolverLimits
from companion.planner._options import PlannerOptions
from companion.planner._types import CostKind, Direction, OuterPoint, PlanSamples, Scenario
from companion.planner._warmstart import fit_controls, sample_profile, speed_profile
from companion.planner.dubins import DubinsPath, DubinsSegment, DubinsToCircle, SegmentKind

FloatArray = NDArray[np.float64]

__all__ = [
    "Candidate",
    "DirectionSearch",
    "candidate_samples",
    "path_length_m",
    "scenario_turn_radius_m",
    "solver_limits",
    "speed_squared_integral",
]


def solver_limits(lim: VehicleLimits, margin: float, turn_radius_m: float | None = None) -> SolverLimits:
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
        # turn_radius_m: a moving hover vehicle with r_min 0 holds one (companion.planner._hover.solver_turn_radius_m)
        r_min_m=(lim.r_min_m if turn_radius_m is None else turn_radius_m) * (1 + m),
        a_lat_max_mps2=lim.accel_lat_max_mps2 * (1 - m),
        hover_accel_mps2=lim.hover_accel_mps2 * (1 - m) if lim.can_hover else 0.0,
    )


def scenario_turn_radius_m(scenario: Scenario) -> float:
    """The turn radius the solve holds for ``scenario``, m (:func:`companion.planner._hover.solver_turn_radius_m`)."""
    return solver_turn_radius_m(scenario.limits, scenario.circle.radius_m, scenario.start.speed_mps)


@dataclass(slots=True)
class Candidate:
    direction: Direction
    result: InnerResult
    problem: InnerProblem
    feasible: bool
    outer: list[OuterPoint]
    refined_from_steps: int = 0  #: the step count of the plan this one refines (0: not a refinement)
    warm: DubinsToCircle | None = None  #: the analytic path its search was warm-started from


class DirectionSearch:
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
        self.scenario = scenario
        self.db = db = _hover_warm_path(scenario, db)
        self.cost = cost
        self.opt = options
        self.lim = solver_limits(scenario.limits, options.margin, scenario_turn_radius_m(scenario))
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
        return self._bisect(lo, hi, tol, profile, max_iter=self.opt.inner_max_iter)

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
            r2, ok2 = self.evaluate(t_try, max_iter=self.opt.tie_max_iter, x0=self._quicker_warm_start(t0, t_try))
            return t_try if ok2 and r2.cost <= certified else t0
        step = 1.0 + self.opt.walk_step_rel
        pts = [(t0, res.cost)]
        t = t0
        for _ in range(8):
            if self.exhausted:
                break
            t *= step
            r2, ok2 = self.evaluate(t, max_iter=self.opt.probe_max_iter)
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

    def _quicker_warm_start(self, t_f_s: float, t_quick_s: float) -> FloatArray | None:
        """A warm start at ``t_quick_s`` for the plan at ``t_f_s``: its own path, flown quicker by blending its
        speed profile with the quickest one along that path (:meth:`FixedPathProfile.sample_between`), so that the
        solve starts on the circle; None (start from the last optimum) where that blend does not exist."""
        cand = self.candidate(t_f_s)
        assert cand is not None
        profile = fixed_path_profile(
            candidate_samples(cand, self.scenario), self.lim, self.R, self.db.arrival_direction
        )
        prob = self._problem(t_quick_s)
        between = profile.sample_between(t_quick_s, prob.N)
        if between is None:
            return None
        return prob.variables(fit_controls(self.p0, self.v0, between[0], between[1], t_quick_s))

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
            x0 = prob.variables(self._retimed(accel, t, prob))
            res, ok = self.evaluate(t_next, x0=x0, max_iter=self.opt.walk_down_iter)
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
                        self.evaluate(tv, max_iter=self.opt.probe_max_iter)
                return
            if i != 0 or len(pts) < 2:
                return
            (t1, j1), (t2, _) = pts[0], pts[1]
            res, ok = self.evaluate(t1 + 0.382 * (t2 - t1), max_iter=self.opt.probe_max_iter)
            if not ok or res.cost >= j1:
                return

    def search_time(self, profile: FixedPathProfile, shortest: Candidate, *, t_lower_s: float = 0.0) -> list[float]:
        """Final times of feasible plans quicker than ``shortest`` (the distance plan), quickest last.

        The first solve flies ``profile`` (the quickest profile along the distance plan's path,
        :mod:`companion.planner._fixed_path`) ``time_profile_slack`` slower, and if that fails with more slack;
        if that fails too, it bisects between the failed final time and the distance plan's, warm-started from the
        distance plan (``time_bisect_probes`` solves). From the first feasible plan (or the distance plan) it steps
        down in t_f by ``time_rel_tol`` while the plans stay feasible, each from the last optimum in at most
        ``time_step_iter`` iterations, and never down to a final time whose solve has failed. No final time below
        ``t_lower_s`` (the least flight time the plan is reported against, :func:`companion.planner._bound.
        min_time_s`) or within ``time_bound_margin`` of it is solved: a plan within ``time_rel_tol`` of it is as
        good as the steps can tell, and such a solve fails (on seeds 1-3 none came back feasible, and they were
        a third of the failed ``time`` solves, the costly kind). Every decision counts iterations, never wall
        time, so the plan does not depend on the load.
        """
        opt = self.opt
        t_upper = shortest.result.t_f_s
        t_least = t_lower_s * (1 + opt.time_bound_margin)  # no solve below this
        found: list[float] = []
        for slack in opt.time_profile_slack:
            t_f = profile.duration_s * (1 + slack)
            if t_f >= t_upper * (1 - opt.time_rel_tol) or self.exhausted:
                break
            if t_f < t_least:
                continue
            prob = self._problem(t_f)
            pos, vel = profile.sample(t_f, prob.N)
            x0 = prob.variables(fit_controls(self.p0, self.v0, pos, vel, t_f))
            _, ok = self.evaluate(t_f, max_iter=opt.time_probe_iter, x0=x0)
            if ok:
                found.append(t_f)
                break
        t_f = found[-1] if found else t_upper
        if not found:  # from the distance plan, its controls retimed onto this search's grid
            prob = self._problem(t_upper * (1 - opt.time_rel_tol))
            self.last_x = prob.variables(self._retimed(shortest.result.accel_ne, t_upper, prob))
            failed = [t for t, p in self.results.items() if not p[2]]
            lo = max(failed, default=None)  # the profile's failed solve: bisect towards it, each from the last optimum
            for _ in range(opt.time_bisect_probes if lo is not None else 0):
                assert lo is not None
                if self.exhausted or t_f - lo <= opt.time_rel_tol * t_f:
                    break
                mid = max(0.5 * (lo + t_f), t_least)
                if mid >= t_f:
                    break
                _, ok = self.evaluate(mid, max_iter=opt.time_probe_iter)
                if ok:
                    t_f = mid
                    found.append(mid)
                else:
                    lo = mid
        failed_s = max((t for t, p in self.results.items() if not p[2]), default=0.0)
        for _ in range(opt.time_steps_down):
            if self.exhausted:
                break
            t_f *= 1 - opt.time_rel_tol
            if t_f < t_least or t_f <= failed_s:  # failed from the profile or in the bisection: fails again
                break
            _, ok = self.evaluate(t_f, max_iter=opt.time_step_iter)  # from the last optimum (same grid)
            if not ok:
                break
            found.append(t_f)
        return found

    def candidate(self, t_f: float | None) -> Candidate | None:
        if t_f is None:
            return None
        res, prob, ok = self.results[round(t_f, 9)]
        return Candidate(self.db.arrival_direction, res, prob, ok, list(self.outer), warm=self.db)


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


def candidate_samples(cand: Candidate, scenario: Scenario) -> PlanSamples:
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
