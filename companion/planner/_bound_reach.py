"""The fast-start bound by reachable sets: what the vehicle can reach while it brakes, then the v_min bound.

Frame: local NED, horizontal plane; headings from north towards east; a positive curvature turns right (``cw``).
(The word lengths are computed in :mod:`companion.planner._bound_side`'s internal frame.)

**Setting** (as in :mod:`companion.planner._bound_start`). Along a feasible path, parametrised by its arc length
``s``, ``v(s)^2 >= V(s)^2 = max(v_min^2, v0^2 - 2 |a_x,lo| s)``, so the heading ``theta(s)`` is Lipschitz with
``-K_L(s) <= theta'(s) <= K_R(s)``, ``K_R(s) = min(1/r_min, a_y,hi / V(s)^2)``, ``K_L(s) = min(1/r_min,
|a_y,lo| / V(s)^2)``; both are non-decreasing and reach the v_min values ``1/r_L``, ``1/r_R``
(:func:`companion.planner._bound_side.side_radii_m`) at the braking distance ``s_b``. Write
``Theta_side(s) = int_0^s K_side`` and ``e(theta)`` for the unit vector of a heading.

**Theorem.** For a final heading ``theta_f`` let ``I(s)`` be the interval ``[max(theta0 - Theta_L(s), theta_f -
int_s^s_b K_R), min(theta0 + Theta_R(s), theta_f + int_s^s_b K_L)]`` and ``C(theta_f) = int_0^s_b conv e(I(s))
ds`` (a compact convex set, the integral of a set-valued map). Let ``D(p, theta)`` be the shortest path to the
circle, arriving in the given direction, from the pose ``(p, theta)`` with curvature in ``[-1/r_L, 1/r_R]``
(:mod:`companion.planner._bound_side`'s theorem; with ``r_L = r_R`` the classic Dubins bound). Every feasible
transfer at least ``s_b`` long is at least

    ``s_b + min { D(p0 + u, theta_f) : theta0 - Theta_L(s_b) <= theta_f <= theta0 + Theta_R(s_b), u in
    C(theta_f) }``

long.

*Proof.* Take a feasible path of length ``L >= s_b`` and put ``theta_f = theta(s_b)``, ``u = p(s_b) - p0``.
Integrating the curvature bounds forward from ``s = 0`` gives ``theta0 - Theta_L(s) <= theta(s) <= theta0 +
Theta_R(s)``, and backward from ``s_b``: ``theta_f - int_s^s_b K_R <= theta(s) <= theta_f + int_s^s_b K_L``; so
``theta(s)`` lies in ``I(s)`` (which is therefore not empty), ``theta_f`` in the stated range, and ``u = int_0^s_b
e(theta(s)) ds`` in ``C(theta_f)`` (``e(theta(s))`` is a measurable selection of ``conv e(I(s))``). The rest of
the path, ``L - s_b`` long, flies at ``v >= v_min``, so its curvature lies in ``[-1/r_L, 1/r_R]``, and it goes
from the pose ``(p0 + u, theta_f)`` to a pose tangent to the circle in the arrival direction: ``L - s_b >= D(p0 +
u, theta_f)``. QED.

The relaxation is that a selection may chatter between headings (the convex hull): it forgets that the heading
changes continuously inside ``I(s)``. Where ``K_L = K_R`` throughout the fast start compresses better
(:mod:`companion.planner._bound_start`); the fast-start bound takes the larger of the two. Where the box is
asymmetric only at the start speed (the compression's "not covered" case), this bound sees what the weak side
loses while the vehicle brakes. A transfer shorter than ``s_b`` is bounded as before
(:func:`companion.planner._bound_start.fast_start_bound_m`).

**What is computed, and how.** The arc length ``[0, s]`` up to the split (the planner splits at ``s_b``; the
proof holds for any ``s <= s_b`` with ``s`` for ``s_b``, the rest of the path then at least ``D`` from the pose
at ``s``, and :func:`reach_bounds_m` takes several) is cut into bins; over each bin the interval is widened
outwards (upper Riemann sums of the non-decreasing ``K_side``, at the bin's end going forward and from its start
going backward), so the binned set contains ``C(theta_f)``: the bound stays proven for it. Its support points
(``int e(theta*(s)) ds``, ``theta*(s)`` the heading of ``I(s)`` nearest the direction) are exact sums.

The minimum over ``theta_f`` and ``u`` is numerical, in the sense of the bounds it joins (a sampled minimum of
``D`` over the arrival point, refined by zooming; the compression's rectangle grid). Moving the start by ``u``
changes ``D`` by about ``u`` dotted with its gradient (for a word with a straight, minus the straight's
direction), so over the convex set the least ``D`` sits at the support point in about the direction of steepest
descent. ``D`` is searched over every arrival angle at a representative point of each set (the mean of four
support points); its gradient there is taken by finite differences at the best arrival angle (the envelope
theorem), and ``D`` is searched at the support points in a fan around minus that gradient, their arrival angles
in windows around the representative point's best (and next to each start's own bearing from the centre where
the sets come within two turn radii of the circle). The final heading starts on a grid and is refined around the
best two (``D`` has V-shaped minima in it, where the first arc vanishes, so the step is taken down to a
five-hundredth of the range), each new heading at its parent's best direction; the support direction of the best two
is then refined by halving, and the best few starts polished last (a kink between two words is a V-shaped
minimum in the arrival angle too).

The argument fails where the rest of the path is a single arc: the poses from which one arc joins the circle
(its turning circle touching the circle) form, for a final heading, a circle of positions along which ``D`` has a
V-shaped valley, and an extreme heading history (hard one way, then the other) ends on the set's boundary right
on it. That valley is searched on its own (:func:`_single_arc_tails`, in closed form, over the outer polygon of
the set's support half-planes: a superset, so its least value is at most the set's), on a grid of final
headings of its own (not the main search's), refined. Without it, random cases with a constant curvature bound
came out up to 1 % above the exact answer; with it, within 1e-5 of it.

It also fails next to the circle, where ``D`` has narrow valleys inside the set (a join a few metres away
from some of its points and not from its boundary): where the least tail found is shorter than a v_min turn
radius the split gives no bound (the property tests found such a case; the short-transfer grid and the other
terms still bound it). ``tests/test_planner_bound_reach.py`` checks the enclosing sets by brute force, the
sampled minimum against a search about ten times denser and against the exact answer where the curvature bound
is constant (the relaxation then contains the shortest path's own state), and the bound against flown feasible
paths and the planner's plans.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from companion.dynamics import VehicleLimits
from companion.planner._bound_side import arrival_angles, periodic_minima, side_start_centres, side_word_lengths
from companion.planner.dubins import TWO_PI

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

__all__ = ["heading_intervals", "reach_bounds_m", "support_points"]

#: bins over the split's arc length (finer: a tighter enclosing set)
_BINS = 64
#: final headings on the first grid, and refinement rounds (each halves the spacing around the two best)
_HEADINGS = 7
_HEADING_ROUNDS = 4
#: the best final heading's neighbours in a refinement round, in steps (its step then a third)
_BEST_OFFSETS = np.array([-2.0, -1.0, 1.0, 2.0]) / 3.0
#: support directions: a fan around the bearing to the best arrival point (rad), and four fixed ones
_FAN_RAD = np.radians([-25.0, 0.0, 25.0])
_FIXED_RAD = np.linspace(0.0, TWO_PI, 4, endpoint=False)
_ONE = np.zeros(1)
#: halvings of the support direction around the best final headings' best
_DIRECTION_ROUNDS = 5
#: the polygon (support directions) in which the single-arc valley is sampled, and its points on the valley
_POLYGON_RAD = np.linspace(0.0, TWO_PI, 16, endpoint=False)
#: the valley's own grid of final headings, and its refinement rounds (each a third of the step)
_VALLEY_HEADINGS = 33
_VALLEY_ROUNDS = 3
#: the step of the finite differences of D at the representative point, m
_NUDGE_M = 0.5
#: the least tail (in turn radii at v_min) for which the sampled minimum is trusted (module docstring)
_SHORT_TAIL = 1.0
#: the starts polished at the end (per problem), and the zoom rounds they get
_POLISH = 4
_POLISH_ROUNDS = 6
#: the first arrival-angle sweep (points over the full turn), the basins kept, and the zoom after it
_SWEEP = 120
_KEEP = 2
_ZOOM_OFFSETS = np.linspace(-1.0, 1.0, 7)
#: the zoom of the few starts searched first and last (more points per round, fewer rounds)
_FINE_OFFSETS = np.linspace(-1.0, 1.0, 21)
_FINE_ROUNDS = 2
#: the window (rad, half-width) searched around a parent start's best arrival angles for a nearby start
_WINDOW_RAD = 0.12
_WINDOW_POINTS = 9
_WINDOW_STEP_RAD = 2.0 * _WINDOW_RAD / (_WINDOW_POINTS - 1)
_WINDOW_NEAR_RAD = np.linspace(-_WINDOW_RAD, _WINDOW_RAD, _WINDOW_POINTS)  # the window's offsets
_WINDOW_ROUNDS = 2
#: arrival angles either side of a start's bearing from the centre, searched where the start is near the circle
_NEAR_BEARING_RAD = np.concatenate(
    [-np.logspace(-4.0, math.log10(0.3), 5)[::-1], [0.0], np.logspace(-4.0, math.log10(0.3), 5)]
)


def _curvature_sums(limits: VehicleLimits, v0_mps: float, s_end_m: float) -> tuple[float, FloatArray, FloatArray]:
    """``(ds, K_L ds, K_R ds)``: the bins of ``[0, s_end]`` and the most each bin turns left and right (its
    curvature bound at the bin's end: the bounds are non-decreasing), m and rad (bins,)."""
    ds = s_end_m / _BINS
    ends = np.linspace(ds, s_end_m, _BINS)
    v2 = np.maximum(limits.v_min_mps**2, v0_mps**2 - 2.0 * -limits.accel_body_x_mps2[0] * ends)
    k_turn = 1.0 / limits.r_min_m if limits.r_min_m > 0.0 else math.inf
    k_l = np.minimum(k_turn, -limits.accel_body_y_mps2[0] / v2) * ds
    k_r = np.minimum(k_turn, limits.accel_body_y_mps2[1] / v2) * ds
    return ds, k_l, k_r


def heading_intervals(
    heading_rad: float, turn_l: FloatArray, turn_r: FloatArray, theta_f_rad: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """``(lo, hi)``: the binned intervals ``I(s)`` (module docstring), widened outwards, for final headings
    ``theta_f_rad`` (k,), rad (k, bins). ``turn_l``/``turn_r`` (k, bins): the most each bin turns left/right."""
    return _intervals(_turn_bounds(heading_rad, turn_l, turn_r), theta_f_rad)


def _turn_bounds(
    heading_rad: float, turn_l: FloatArray, turn_r: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The parts of :func:`heading_intervals` that do not depend on the final heading, rad (k, bins): the least
    and most heading going forward (``theta0 -/+ Theta_side`` at each bin's end) and the most turn left and right
    from each bin's start to the split (computed once per problem and indexed, not once per support call)."""
    fwd_lo = heading_rad - np.cumsum(turn_l, axis=1)
    fwd_hi = heading_rad + np.cumsum(turn_r, axis=1)
    bwd_l = np.cumsum(turn_l[:, ::-1], axis=1)[:, ::-1]
    bwd_r = np.cumsum(turn_r[:, ::-1], axis=1)[:, ::-1]
    return fwd_lo, fwd_hi, bwd_l, bwd_r


def _intervals(
    bounds: tuple[FloatArray, FloatArray, FloatArray, FloatArray], theta_f_rad: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """:func:`heading_intervals` from its :func:`_turn_bounds` (one row per final heading)."""
    fwd_lo, fwd_hi, bwd_l, bwd_r = bounds
    tf = np.asarray(theta_f_rad, dtype=float)[:, None]
    lo = np.maximum(fwd_lo, tf - bwd_r)
    hi = np.minimum(fwd_hi, tf + bwd_l)
    return lo, np.maximum(hi, lo)


def support_points(ds: FloatArray, lo: FloatArray, hi: FloatArray, direction_rad: FloatArray) -> FloatArray:
    """The points of the binned sets (one per row of ``lo``/``hi``, (k, bins), bins ``ds`` (k,) long) furthest in
    each direction (``direction_rad`` (k, q), NED angles): (k, q, 2) north-east offsets from the start, m."""
    phi = np.asarray(direction_rad, dtype=float)[:, :, None]
    lo3, hi3 = lo[:, None, :], hi[:, None, :]
    # np.mod(phi - lo, 2 pi), as numpy defines it for a positive divisor (the exact fmod, a turn added where it is
    # negative), at a third of its cost
    wrapped = np.fmod(phi - lo3, TWO_PI)
    np.add(wrapped, TWO_PI, out=wrapped, where=wrapped < 0.0)
    inside = wrapped <= hi3 - lo3
    nearer_lo = np.cos(lo3 - phi) >= np.cos(hi3 - phi)
    # each bin's heading is the direction (inside its interval) or the nearer end: its cosine and sine are picked
    # from those of the (k, q) directions and (k, bins) ends rather than computed over all (k, q, bins)
    sums = []
    for unit in (np.cos, np.sin):
        of_best = np.where(nearer_lo, unit(lo)[:, None, :], unit(hi)[:, None, :])
        np.copyto(of_best, unit(phi), where=inside)
        sums.append(of_best.sum(axis=2))
    return np.stack(sums, axis=2) * ds[:, None, None]


class _Search:
    """Least word length to the circle from many start poses, each with its own arrival direction."""

    def __init__(self, centre_ne: FloatArray, radius_m: float, r_left_m: float, r_right_m: float) -> None:
        self.centre_ne = np.asarray(centre_ne, dtype=float)
        self.centre_xy = self.centre_ne[::-1]
        self.radius_m, self.r_l, self.r_r = radius_m, r_left_m, r_right_m

    def lengths(
        self,
        xy: FloatArray,
        th: FloatArray,
        turn: FloatArray,
        phi: FloatArray,
        start_centres: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None,
    ) -> FloatArray:
        """Least word length (k, m) from the starts ``xy`` (k, 2), ``th`` (k,) (internal frame) to the arrival
        angles ``phi`` (k, m), m; ``start_centres``: :meth:`start_centres` of these starts, if already known."""
        gx = self.centre_xy[0] + self.radius_m * np.cos(phi)
        gy = self.centre_xy[1] + self.radius_m * np.sin(phi)
        return side_word_lengths(
            xy[:, 0, None], xy[:, 1, None], th[:, None], gx, gy, phi + turn[:, None], self.r_l, self.r_r, start_centres
        )

    def start_centres(self, xy: FloatArray, th: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """The turning centres of the starts ``xy`` (k, 2), ``th`` (k,) that :meth:`lengths` needs: computed once
        for a search's sweep and all its zoom rounds, which share the starts."""
        return side_start_centres(xy[:, 0, None], xy[:, 1, None], th[:, None], self.r_l, self.r_r)

    def run(
        self,
        starts_ne: FloatArray,
        heading_rad: FloatArray,
        turn: FloatArray,
        phi: FloatArray,
        half: float,
        rounds: int,
        offsets: FloatArray = _ZOOM_OFFSETS,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Least length per start (k,), m, over the arrival angles ``phi`` (k, m, sorted per row) and ``rounds``
        zooms of half-width ``half`` (rad, the step of ``phi``) around the best ``_KEEP`` local minima; the angles
        those zooms end at (k, _KEEP), rad, and the lengths there (k, _KEEP), m (already computed: the gradient
        step reuses them instead of calling the kernel again). ``turn`` (k,): the arrival heading's offset from
        the arrival angle (+pi/2 ``ccw``, -pi/2 ``cw``, internal frame)."""
        xy = np.asarray(starts_ne, dtype=float)[:, ::-1]
        th = math.pi / 2.0 - np.asarray(heading_rad, dtype=float)
        turn_centres_m = self.start_centres(xy, th)
        values = self.lengths(xy, th, turn, phi, turn_centres_m)
        is_min = periodic_minima(values)
        order = np.argsort(np.where(is_min, values, np.inf), axis=1)[:, :_KEEP]
        k = len(xy)
        rows, cols = (
            np.arange(k)[:, None],
            np.arange(order.shape[1])[None, :],
        )  # np.take_along_axis's picks, by fancy indexing (a tenth of its per-call cost)
        centres, at_centres = phi[rows, order], values[rows, order]
        best = values.min(axis=1)
        for _ in range(rounds):
            grid = centres[:, :, None] + half * offsets[None, None, :]
            vals = self.lengths(xy, th, turn, grid.reshape(k, -1), turn_centres_m).reshape(grid.shape)
            j = np.argmin(vals, axis=2)
            centres, at_centres = grid[rows, cols, j], vals[rows, cols, j]
            best = np.minimum(best, vals.min(axis=(1, 2)))
            half *= 2.0 / (len(offsets) - 1)  # one step of the zoom's grid either side
        return best, centres, at_centres

    def goal_ne(self, phi: FloatArray) -> FloatArray:
        """The arrival point of arrival angle ``phi`` (internal frame), NED (..., 2), m."""
        return self.centre_ne + self.radius_m * np.stack([np.sin(phi), np.cos(phi)], axis=-1)


def _window(
    centres: FloatArray, starts_ne: FloatArray | None = None, centre_ne: FloatArray | None = None
) -> FloatArray:
    """Arrival angles (k, m) around each row's ``centres`` (k, _KEEP), rad, sorted: the first search of a start
    close to one already searched. With ``starts_ne`` (k, 2), also the angles next to each start's own bearing
    from the circle's centre (``centre_ne``), where a start near the circle joins it, in a basin that moves with
    the start and is far narrower than the window's step."""
    phi = (centres[:, :, None] + _WINDOW_NEAR_RAD[None, None, :]).reshape(len(centres), -1)
    if starts_ne is not None and centre_ne is not None:
        rel = starts_ne - centre_ne
        bearing = np.arctan2(rel[:, 0], rel[:, 1])  # internal frame: x = east, y = north
        phi = np.concatenate([phi, bearing[:, None] + _NEAR_BEARING_RAD[None, :]], axis=1)
    return np.sort(np.mod(phi, TWO_PI), axis=1)


def _single_arc_tails(
    support_ne: FloatArray,
    normals_rad: FloatArray,
    theta_f_rad: FloatArray,
    direction: FloatArray,
    centre_ne: FloatArray,
    radius_m: float,
    side_radii_m: tuple[float, float],
) -> FloatArray:
    """Per row, the least length of a single arc to the circle from the points of an outer polygon of the set
    with heading ``theta_f_rad`` (k,), m (inf if none). The polygon is the intersection of the half-planes
    ``n . x <= n . support`` for the support points ``support_ne`` (k, q, 2 NED) in the directions
    ``normals_rad`` (q,): it contains the set, so its least value is at most the set's.

    ``direction`` (k,): +1 ``cw``, -1 ``ccw``. The poses from which one arc joins the circle are those whose turning
    circle touches it (inside it, turning with it; outside, turning against it): for a final heading, a circle
    of positions. ``D`` has a V-shaped valley along it (off it the path needs another piece), which the support
    points meet only by chance (an extreme heading history, turning hard one way and then the other, ends on the
    set's boundary and on the valley). Along the valley the arc's length is monotone between the points where it
    crosses the polygon's sides, so its least over the polygon is at one of those crossings, which are exact.
    """
    normals = np.stack([np.cos(normals_rad), np.sin(normals_rad)], axis=1)  # (q, 2)
    h = np.einsum("kqi,qi->kq", support_ne, normals)  # the support function, (k, q)
    right = np.stack([-np.sin(theta_f_rad), np.cos(theta_f_rad)], axis=1)  # NED, to the right of the heading
    best = np.full(len(theta_f_rad), np.inf)
    for sense, r in ((1.0, side_radii_m[1]), (-1.0, side_radii_m[0])):  # right (cw) then left (ccw) arcs
        inward = sense == direction  # turning with the circle: its turning circle inside the circle
        rho = np.where(inward, radius_m - r, radius_m + r)
        # the turning centre on the circle of radius rho about the target's centre, the vehicle r to its side: the
        # vehicle on a_ne + rho e(psi); it crosses the side of normal phi_k where cos(psi - phi_k) = gamma_k
        a_ne = centre_ne[None, :] - sense * r * right
        gamma = (h - a_ne @ normals.T) / np.maximum(rho, 1e-9)[:, None]
        beta = np.arccos(np.clip(gamma, -1.0, 1.0))
        psi = np.concatenate([normals_rad[None, :] - beta, normals_rad[None, :] + beta], axis=1)  # (k, 2q)
        unit = np.stack([np.cos(psi), np.sin(psi)], axis=2)  # NED angles: (north, east) = (cos, sin)
        c_turn = centre_ne[None, None, :] + rho[:, None, None] * unit
        p = c_turn - sense * r * right[:, None, :]
        inside = np.all(np.einsum("kmi,qi->kmq", p, normals) <= h[:, None, :] + 1e-6, axis=2)
        # where the arc touches the circle: on the line of centres, beyond the turning centre if it is inside
        to_touch = (c_turn - centre_ne[None, None, :]) * np.where(inward, 1.0, -1.0)[:, None, None]
        b_touch = np.arctan2(to_touch[..., 1], to_touch[..., 0])  # bearing from the turning centre
        b_now = np.arctan2(p[..., 1] - c_turn[..., 1], p[..., 0] - c_turn[..., 0])
        length = r * np.mod(sense * (b_touch - b_now), TWO_PI)  # a right turn's bearing grows
        ok = inside & (rho > 0.0)[:, None]
        best = np.minimum(best, np.where(ok, length, np.inf).min(axis=1))
    return best


def reach_bounds_m(
    limits: VehicleLimits,
    start_ne: FloatArray,
    v0_mps: float,
    heading_rad: float,
    centre_ne: FloatArray,
    radius_m: float,
    directions: list[str],
    side_radii_m: tuple[float, float],
    splits_m: list[float],
) -> dict[str, float]:
    """The theorem's bound (module docstring) per arrival direction, the largest over the split points
    ``splits_m`` (each in ``(0, s_b]``), m: a bound for the transfers at least ``max(splits_m)`` long.

    ``side_radii_m``: ``(r_L, r_R)`` at v_min (equal for a symmetric box).
    """
    p0 = np.asarray(start_ne, dtype=float)
    search = _Search(centre_ne, radius_m, *side_radii_m)
    problems = [(d, s) for d in directions for s in splits_m]
    n_p = len(problems)
    sums = [_curvature_sums(limits, v0_mps, s) for _, s in problems]
    ds_p = np.array([x[0] for x in sums])
    turn_l_p = np.stack([x[1] for x in sums])  # (P, bins)
    turn_r_p = np.stack([x[2] for x in sums])
    turn_p = np.array([math.pi / 2.0 if d == "ccw" else -math.pi / 2.0 for d, _ in problems])
    th_lo = heading_rad - turn_l_p.sum(axis=1)
    th_hi = heading_rad + turn_r_p.sum(axis=1)
    # a start whose sets may come within a few turn radii of the circle: search its own near basin everywhere
    to_circle_m = abs(float(np.hypot(*(p0 - search.centre_ne))) - radius_m)
    near = to_circle_m < max(splits_m) + 2.0 * max(side_radii_m)

    bounds_p = _turn_bounds(heading_rad, turn_l_p, turn_r_p)  # (P, bins) each

    def support(rows: IntArray, tf: FloatArray, dirs: FloatArray) -> FloatArray:
        lo, hi = _intervals((bounds_p[0][rows], bounds_p[1][rows], bounds_p[2][rows], bounds_p[3][rows]), tf)
        return np.asarray(support_points(ds_p[rows], lo, hi, dirs) + p0, dtype=np.float64)

    # every start searched: its problem, pose, least length so far and the arrival angles it ended at
    pool_rows: list[IntArray] = []
    pool_xy: list[FloatArray] = []
    pool_tf: list[FloatArray] = []
    pool_d: list[FloatArray] = []
    pool_arr: list[FloatArray] = []

    def record(rows: IntArray, xy: FloatArray, tf: FloatArray, d: FloatArray, arr: FloatArray) -> None:
        pool_rows.append(rows)
        pool_xy.append(xy)
        pool_tf.append(tf)
        pool_d.append(d)
        pool_arr.append(arr)

    def fan(
        rows: IntArray, tf: FloatArray, bearing: FloatArray, arrivals: FloatArray, spread: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Per row: least D over the support points in the directions ``bearing + spread`` ((k,) + (q,)), m,
        searched around ``arrivals`` (k, _KEEP); the best point's arrival angles (k, _KEEP) and direction (k,)."""
        pts = support(rows, tf, bearing[:, None] + spread[None, :])
        k, q = pts.shape[:2]
        r_q, tf_q = np.repeat(rows, q), np.repeat(tf, q)
        d, arr, _ = search.run(
            pts.reshape(-1, 2),
            tf_q,
            turn_p[r_q],
            _window(np.repeat(arrivals, q, axis=0), *((pts.reshape(-1, 2), search.centre_ne) if near else ())),
            _WINDOW_STEP_RAD,
            _WINDOW_ROUNDS,
        )
        record(r_q, pts.reshape(-1, 2), tf_q, d, arr)
        j = np.argmin(d.reshape(k, q), axis=1)
        return d.reshape(k, q)[np.arange(k), j], arr.reshape(k, q, -1)[np.arange(k), j], bearing + spread[j]

    # the first grid of final headings: the set's representative point (the mean of four support points: inside
    # it) searched over every arrival angle, the direction in which D falls fastest there (finite differences),
    # and the support points in a fan around that direction
    rows = np.repeat(np.arange(n_p), _HEADINGS)
    tf = th_lo[rows] + np.tile(np.linspace(0.0, 1.0, _HEADINGS), n_p) * (th_hi - th_lo)[rows]
    k = len(rows)
    rep = support(rows, tf, np.broadcast_to(_FIXED_RAD, (k, len(_FIXED_RAD)))).mean(axis=1)
    d_rep, arrivals, at = search.run(
        rep,
        tf,
        turn_p[rows],
        arrival_angles(rep[:, ::-1], search.centre_xy, _SWEEP),
        TWO_PI / _SWEEP,
        _FINE_ROUNDS,
        _FINE_OFFSETS,
    )
    record(rows, rep, tf, d_rep, arrivals)
    # the gradient at the best arrival angle found (the envelope theorem: the same as D's own where D is smooth)
    # (the lengths at the zoom's end points come from the search; both nudged points in one kernel call)
    j_best = np.argmin(at, axis=1)
    phi_best, d_at = arrivals[np.arange(k), j_best], at[np.arange(k), j_best]
    nudged = np.concatenate([rep + np.array([_NUDGE_M, 0.0]), rep + np.array([0.0, _NUDGE_M])])
    d_nudged = search.lengths(
        nudged[:, ::-1], np.tile(math.pi / 2.0 - tf, 2), np.tile(turn_p[rows], 2), np.tile(phi_best, 2)[:, None]
    )[:, 0]
    d_north, d_east = d_nudged[:k], d_nudged[k:]
    bearing = np.arctan2(d_at - d_east, d_at - d_north)  # minus the gradient
    values, arrivals, bearing = fan(rows, tf, bearing, arrivals, _FAN_RAD)
    values = np.minimum(values, d_rep)
    # refine the final heading: around each problem's best, two headings either side a third of a step apart (its
    # step then a third); around its second best, one either side half a step away (its step then halved). D
    # has V-shaped minima in the final heading too (where the first arc vanishes), so the step must get small
    step = (th_hi - th_lo)[rows] / (_HEADINGS - 1)
    for _ in range(_HEADING_ROUNDS):
        order = [np.flatnonzero(rows == j)[np.argsort(values[rows == j])] for j in range(n_p)]
        firsts = np.array([o[0] for o in order])
        seconds = np.array([o[1] for o in order if len(o) > 1], dtype=np.intp)
        parent = np.concatenate([np.repeat(firsts, len(_BEST_OFFSETS)), np.repeat(seconds, 2)])
        offsets = np.concatenate([np.tile(_BEST_OFFSETS, len(firsts)), np.tile([-0.5, 0.5], len(seconds))])
        new_tf = np.clip(tf[parent] + offsets * step[parent], th_lo[rows[parent]], th_hi[rows[parent]])
        new_step = step[parent] * np.where(np.abs(offsets) == 0.5, 0.5, 1.0 / 3.0)
        step[firsts] *= 1.0 / 3.0
        step[seconds] *= 0.5
        # one support point per new heading: in the direction that was best for its parent
        new_vals, new_arr, _ = fan(rows[parent], new_tf, bearing[parent], arrivals[parent], _ONE)
        rows, tf, step = (
            np.concatenate([rows, rows[parent]]),
            np.concatenate([tf, new_tf]),
            np.concatenate([step, new_step]),
        )
        bearing, arrivals = np.concatenate([bearing, bearing[parent]]), np.concatenate([arrivals, new_arr])
        values = np.concatenate([values, new_vals])
    # the support direction of the best two final headings of each problem, refined by halving (the fan's step is
    # coarse: where the set has corners D changes to first order as the support point moves round it)
    order = [np.flatnonzero(rows == j)[np.argsort(values[rows == j])[:2]] for j in range(n_p)]
    sel = np.concatenate(order)
    d_sel, arr_sel, dir_sel = values[sel], arrivals[sel], bearing[sel]
    delta = float(_FAN_RAD[1] - _FAN_RAD[0]) if len(_FAN_RAD) > 1 else 0.2
    for _ in range(_DIRECTION_ROUNDS):
        delta *= 0.5
        d_new, arr_new, dir_new = fan(rows[sel], tf[sel], dir_sel, arr_sel, np.array([-delta, delta]))
        better = d_new < d_sel
        d_sel = np.where(better, d_new, d_sel)
        arr_sel = np.where(better[:, None], arr_new, arr_sel)
        dir_sel = np.where(better, dir_new, dir_sel)

    # the single-arc valley of D (see _single_arc_tails): on a grid of final headings of its own, refined around
    # its best
    def valley(v_rows: IntArray, v_tf: FloatArray) -> FloatArray:
        pts = support(v_rows, v_tf, np.broadcast_to(_POLYGON_RAD, (len(v_rows), len(_POLYGON_RAD))))
        sign = np.where(turn_p[v_rows] < 0.0, 1.0, -1.0)  # cw arrives at -pi/2 from the arrival angle
        return _single_arc_tails(pts, _POLYGON_RAD, v_tf, sign, search.centre_ne, radius_m, side_radii_m)

    grid_rows = np.repeat(np.arange(n_p), _VALLEY_HEADINGS)
    grid_tf = th_lo[grid_rows] + np.tile(np.linspace(0.0, 1.0, _VALLEY_HEADINGS), n_p) * (th_hi - th_lo)[grid_rows]
    arc_rows, arc_tf = grid_rows, grid_tf
    arcs = valley(arc_rows, arc_tf)
    v_step = (th_hi - th_lo) / (_VALLEY_HEADINGS - 1)
    for _ in range(_VALLEY_ROUNDS):
        v_step = v_step / 3.0
        top = np.array([np.flatnonzero(arc_rows == j)[np.argmin(arcs[arc_rows == j])] for j in range(n_p)])
        new_rows = np.repeat(arc_rows[top], 4)
        new_tf = np.clip(
            np.repeat(arc_tf[top], 4) + np.tile([-2.0, -1.0, 1.0, 2.0], n_p) * np.repeat(v_step, 4),
            th_lo[new_rows],
            th_hi[new_rows],
        )
        arc_rows, arc_tf = np.concatenate([arc_rows, new_rows]), np.concatenate([arc_tf, new_tf])
        arcs = np.concatenate([arcs, valley(new_rows, new_tf)])
    # polish: the best few starts of each problem, their arrival angles zoomed on (a kink between two words is a
    # V-shaped minimum, whose sampled value is above it by its slope times the step)
    all_rows, all_xy, all_tf = np.concatenate(pool_rows), np.concatenate(pool_xy), np.concatenate(pool_tf)
    all_d, all_arr = np.concatenate(pool_d), np.concatenate(pool_arr)
    best = np.concatenate(
        [np.flatnonzero(all_rows == j)[np.argsort(all_d[all_rows == j])[:_POLISH]] for j in range(n_p)]
    )
    half = _WINDOW_STEP_RAD * (2.0 / (len(_ZOOM_OFFSETS) - 1)) ** _WINDOW_ROUNDS
    polished, _, _ = search.run(
        all_xy[best],
        all_tf[best],
        turn_p[all_rows[best]],
        np.sort((all_arr[best][:, :, None] + half * _ZOOM_OFFSETS).reshape(len(best), -1), axis=1),
        half * 2.0 / (len(_ZOOM_OFFSETS) - 1),
        _POLISH_ROUNDS,
        _FINE_OFFSETS,
    )
    all_d[best] = np.minimum(all_d[best], polished)
    r_l, r_r = side_radii_m
    cap = math.pi * (r_l + r_r) if r_l != r_r else math.inf  # the per-side theorem's other case
    out: dict[str, float] = {}
    for j, (d, s) in enumerate(problems):
        tail_m = min(float(all_d[all_rows == j].min()), float(arcs[arc_rows == j].min()))
        # a tail shorter than a turn radius joins the circle close by, where D is irregular over the set (narrow
        # valleys inside it, which the support points miss): no bound from there
        bound = s + min(tail_m, cap) if tail_m >= _SHORT_TAIL * max(side_radii_m) else 0.0
        out[d] = max(out.get(d, 0.0), bound)
    return out
