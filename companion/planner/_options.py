"""The shooting planner's knobs (:class:`PlannerOptions`) and the two sets of them the product uses."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["DEFAULT_PLANNER_OPTIONS", "IN_FLIGHT_PLANNER_OPTIONS", "PlannerOptions"]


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
    walk_down_iter: int = 20  #: ... each in at most this many SLSQP iterations (those that succeed take 2-17)
    #: SLSQP iterations of a probe near a feasible plan (walking up in t_f, polishing the minimum), with no retry
    #: from the speed profile: it starts from that plan's optimum, and an infeasible probe is the costly kind (on
    #: seeds 1-3 the feasible ones took 2-29, while the infeasible ones that ran on took 33-40)
    probe_max_iter: int = 30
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
    #: ... and a refined plan this close to the bound ends the refinement (the second candidate's was never the
    #: better one in the six plans of seeds 1-3 that refined both, and costs as much again)
    refine_enough_rel: float = 0.01
    #: the ``time`` plan's first solves: the quickest profile along the distance plan's path flown this much
    #: slower (the zero-order hold needs some slack at the limits), the next one only if the first fails
    time_profile_slack: tuple[float, ...] = (0.02, 0.05)
    time_probe_iter: int = 20  #: SLSQP iterations of one such first ``time`` solve (a feasible one takes 2-17)
    time_bisect_probes: int = 3  #: if both fail, solves bisecting towards the distance plan's t_f (from its optimum)
    time_rel_tol: float = 0.01  #: then steps down in t_f of this much, each from the last optimum, ...
    time_steps_down: int = 4  #: ... at most this many, while each stays feasible ...
    time_step_iter: int = 6  #: ... in at most this many SLSQP iterations (those that succeed take 2-5)
    #: no ``time`` solve comes this close to the least flight time (``min_time_s``; on seeds 1-3 no solve within
    #: 0.19 % of it came back feasible, and those within 0.15 % were a tenth of the failed ``time`` solves)
    time_bound_margin: float = 0.0015


DEFAULT_PLANNER_OPTIONS = PlannerOptions()
#: What the service plans with: the same search, but it keeps its best plan after 8 s of wall time, so a replan
#: in flight cannot stall for long (the service predicts the start state for the plan's expected latency).
IN_FLIGHT_PLANNER_OPTIONS = PlannerOptions(time_budget_s=8.0)
