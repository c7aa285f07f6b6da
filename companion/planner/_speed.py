"""The ``speed`` cost's outer search over the final time (least integral of speed squared, thesis eq. 5.4).

Why the optimum sits at the slowest profile's duration. Along a path of length ``L`` flown in ``t_f``, the
integral of v^2 is at least ``L^2 / t_f`` (Cauchy-Schwarz), which falls as ``t_f`` grows; but once the vehicle
flies at ``v_min`` all the way it cannot slow down further, and a longer ``t_f`` needs a longer path: the integral
is then ``v_min * L``, which grows with ``t_f``. So J*(t_f) is a V with its kink where the shortest path is flown
at ``v_min`` after braking as hard as allowed: the duration ``t0`` of the *slow* speed profile along the analytic
path (:func:`companion.planner._warmstart.speed_profile`). The zero-order-hold plan's kink is near it, within
about 1 % when the start is near ``v_min``; a start well above ``v_min`` cannot turn at the ``v_min`` radius while
it brakes, so its path is longer than the analytic one and its kink lies up to some 15 % above ``t0``. Near the
kink the curve can be nearly flat on one side before it falls steeply.

The search (every decision compares costs or counts iterations, never wall time):

1. solve at ``t0`` from the slow profile (if that is not feasible: the shortest feasible final time above it,
   found as the distance search finds it, and ``t0`` becomes that; if there is none, the same from the cruise
   profile's duration, as the distance search starts: a short transfer from a fast start cannot fly the slow one);
2. expand upwards from ``t0`` in steps doubling from ``STEP_REL`` while the cost falls (up to ``MAX_ABOVE_REL``);
   if the first step up did not lower it, downwards the same way (to ``MAX_BELOW_REL``). Each probe starts from
   the optimum before it, retimed onto its grid, in at most ``PROBE_MAX_ITER`` iterations (2-8 are needed);
3. refine: probe halfway across the wider gap beside the best plan, at most ``MAX_REFINE`` times, until both
   neighbours are within ``FLAT_REL`` of its cost or ``STEP_REL`` of its final time.

It replaces a golden-section search over ``[0.9, 1.15] x t0`` (about ten solves; the one at ``0.9 t0``, far
below the kink, ran to its iteration limit), which never kept its solve at ``t0``, often the best one. On the
57 speed plans of the first 40 runs of ``companion study tracking --seed 1`` it spends 3.9x less CPU (21.3 s ->
5.4 s), and its plans' integral of v^2 is 0.28 % lower than the golden section's at the median, at worst 0.22 %
higher.
"""

from __future__ import annotations

import math

from companion.planner._search import DirectionSearch

__all__ = ["search_speed"]

#: the first probe step in t_f, relative; later steps of the expansion double it
STEP_REL = 0.005
#: the expansion stops this far from ``t0`` (relative): below it, plans fly faster than the slow profile allows
#: to brake; above it, the golden section this search replaced did not look either
MAX_BELOW_REL, MAX_ABOVE_REL = 0.1, 0.25
#: the refinement stops once both neighbours of the best plan are within this (relative) of its cost: the
#: V between them cannot dip much lower (the speed plans' cost is not compared against any other cost: the
#: switching rule picks the cost from the geometry alone, Section 5.2)
FLAT_REL = 1e-3
#: at most this many refinement probes between the best plan's neighbours
MAX_REFINE = 3
#: iterations allowed to one probe (warm-started from the nearest optimum: 2-8 needed)
PROBE_MAX_ITER = 30


def search_speed(search: DirectionSearch) -> float | None:
    """The final time of the least integral of v^2 found along ``search``'s warm path (None: none feasible)."""
    t0 = max(search.slow.duration_s, search.t_min_s)
    res, ok = search.evaluate(t0, "slow")
    if not ok:
        t_feas = search._shortest_feasible(t0, "slow")
        if t_feas is None:
            # a short transfer from a fast start: it cannot brake to the slow profile and still arrive tangent,
            # so no final time near that profile's is feasible, but quicker ones are: start where the distance
            # search starts, from the cruise profile (study run 174 of seed 1: 122 m at 30 m/s, distance and
            # time plans 4.1 s, the slow profile 5.3 s, and no speed plan before)
            t_feas = search._shortest_feasible(max(search.cruise.duration_s, search.t_min_s), "cruise")
        if t_feas is None:
            return None
        t0 = t_feas
        res, ok = search.evaluate(t0, "slow")  # cached: the feasible end of the bisection
    pts: dict[float, float] = {t0: res.cost}  # t_f -> cost (inf: not feasible)
    up = _expand(search, pts, t0, +1.0)
    if not up:
        _expand(search, pts, t0, -1.0)
    for _ in range(MAX_REFINE):
        if search.exhausted or not _refine(search, pts):
            break
    best_t = min(pts, key=lambda t: (pts[t], t))
    return best_t if math.isfinite(pts[best_t]) else None


def _probe(search: DirectionSearch, pts: dict[float, float], t_from: float, t_to: float) -> float:
    """The cost at ``t_to`` (inf if not feasible), solved from the optimum at ``t_from``; recorded in ``pts``."""
    res = search.results[round(t_from, 9)][0]
    prob = search._problem(t_to)
    x0 = prob.variables(search._retimed(res.accel_ne, t_from, prob))
    r, ok = search.evaluate(t_to, "slow", max_iter=PROBE_MAX_ITER, x0=x0)
    pts[t_to] = r.cost if ok else math.inf
    return pts[t_to]


def _expand(search: DirectionSearch, pts: dict[float, float], t0: float, sign: float) -> bool:
    """Walk from ``t0`` one way in steps doubling from ``STEP_REL`` while the cost falls; True if it fell."""
    limit = MAX_ABOVE_REL if sign > 0 else MAX_BELOW_REL
    t, j, step, fell = t0, pts[t0], STEP_REL, False
    while step <= limit and not search.exhausted:
        t_next = t0 * (1.0 + sign * step)
        j_next = _probe(search, pts, t, t_next)
        if not j_next < j:
            break
        t, j, step, fell = t_next, j_next, 2.0 * step, True
    return fell


def _refine(search: DirectionSearch, pts: dict[float, float]) -> bool:
    """One probe halfway across the wider gap beside the best plan, unless its neighbours are within
    ``FLAT_REL`` or ``STEP_REL`` of it; True if it probed."""
    ts = sorted(pts)
    i = min(range(len(ts)), key=lambda k: (pts[ts[k]], ts[k]))
    t_b, j_b = ts[i], pts[ts[i]]
    sides = [ts[k] for k in (i - 1, i + 1) if 0 <= k < len(ts)]
    if all(pts[t] <= j_b * (1.0 + FLAT_REL) for t in sides):
        return False
    t_far = max(sides, key=lambda t: (abs(t - t_b), -pts[t]))
    if abs(t_far - t_b) <= STEP_REL * t_b:
        return False
    _probe(search, pts, t_b, 0.5 * (t_b + t_far))
    return True
