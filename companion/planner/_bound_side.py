"""The lower bound for a lateral box tighter on one side: a curvature-bounded path with a radius per side.

Frame: local NED, horizontal plane, headings from north towards east; internally (as in
:mod:`companion.planner.dubins`) ``x = east, y = north`` with angles counter-clockwise from east, where a left
(``L``, ccw) turn has radius ``r_L`` and a right (``R``, cw) turn ``r_R``.

**The class.** A feasible path flies at ``v >= v_min``, so its curvature ``a_y / v^2`` lies in
``[-K_L, K_R]`` (left negative, right positive, body +y to the right) with ``K_L = 1 / r_L``,
``r_L = max(r_min, v_min^2 / |a_y,lo|)`` and ``K_R = 1 / r_R``, ``r_R = max(r_min, v_min^2 / a_y,hi)``. It is
a path of that class from the start pose to a pose tangent to the circle in the arrival direction, so it is at
least as long as the shortest such path. The symmetric bound (:mod:`companion.planner._bound`) relaxes the weak
side to the strong side's radius; this one does not.

**Theorem.** Let ``D_w`` be the least length over the six words ``LSL, RSR, LSR, RSL, LRL, RLR`` with a radius
per side (each arc's angle in ``[0, 2 pi)``, both solutions of a ``CCC`` middle circle), over every arrival point.
The shortest path of the class to the circle is at least ``min(D_w, pi (r_L + r_R))`` long.

*Proof.* A path of the class no longer than some feasible one exists to the circle's (closed) set of tangent
poses; the control (the curvature) enters linearly with a compact convex set of values, so a shortest path
exists (Filippov's theorem). It is a shortest path to its own arrival pose, so Pontryagin's principle for the
fixed end point holds: ``x' = cos th, y' = sin th, th' = u``, ``u`` in ``[-K_R, K_L]`` (ccw positive),
``H = l0 + lx cos th + ly sin th + lth u`` minimised by ``u``, ``l0 >= 0``, ``(lx, ly)`` constant,
``lth' = lx sin th - ly cos th``, so ``lth = lx y - ly x + c`` is an affine function of position, and the
minimised ``H`` is zero everywhere (free length, autonomous). A full turn of ``2 pi`` can be cut out of any path
(the same end pose, shorter), so the shortest path has none. Cases:

1. ``(lx, ly) = 0``: ``lth = c`` is a non-zero constant (else ``l0 = 0`` too, a trivial multiplier), so ``u`` is
   one extreme value throughout: a single arc, a degenerate ``CSC``.
2. ``mu = |(lx, ly)| > 0``: ``lth`` is ``mu`` times the signed distance to a line ``l``; off ``l`` the control is
   bang (``L`` on one side, ``R`` on the other). On ``l``, ``H = 0`` gives ``cos(th - psi) = -l0 / mu`` with
   ``psi`` the direction of ``(lx, ly)``: one crossing angle for every point of the path on ``l``.

   a. ``l0 = mu``: every point on ``l`` is a tangency (heading ``psi + pi``). An arc that leaves ``l`` tangentially
      meets it again only after a full turn; a stretch on ``l`` is straight (``y`` constant along ``l`` forces a
      constant heading). Without full turns: an arc, a straight on ``l``, an arc: ``CSC`` (any part may be empty).
   b. ``l0 < mu``: every point on ``l`` is a transversal crossing, so there are finitely many, and the path is
      bang arcs alternating sides. Put ``l`` on the x axis, the cw side above: an arc that crosses upward at
      heading ``alpha`` (``cos alpha = -l0 / mu <= 0``, so ``alpha`` in ``[pi/2, pi)``) meets ``l`` again, by
      the circle's mirror symmetry about the normal through its centre, at heading ``-alpha``, having turned
      ``2 alpha``; the next arc (the other side, the other sense) turns from ``-alpha`` back to ``alpha``: also
      ``2 alpha``. So every *interior* arc, of either side, turns the same ``gamma = 2 alpha >= pi``. With at
      most one interior arc the path is ``CC`` (a degenerate ``CSC``) or ``CCC``; with two or more it has an
      interior ``L`` and an interior ``R`` arc and is at least ``gamma (r_L + r_R) >= pi (r_L + r_R)`` long.

Each ``CSC`` or ``CCC`` word between two given poses is fixed by the poses up to the choice of the ``CCC`` middle
circle (two), and its arcs' angles are fixed modulo ``2 pi``; with no full turns they are the representatives in
``[0, 2 pi)`` that :func:`side_word_lengths` computes. So the shortest path is one of the six words at its own
arrival pose (at least ``D_w`` long) or at least ``pi (r_L + r_R)`` long. QED.

With ``r_L = r_R`` the words are the classic Dubins words; the bound then adds nothing and is not used.

**What is computed.** ``D_w`` is minimised over the arrival point by the same dense sweep and zooming refinement
as :func:`companion.planner._bound_start.min_length_to_circle` (numerical in the same sense as the symmetric
bound); the words' closed forms are below. A start faster than v_min is covered by the fast-start bound's own
theorem applied to this class: the compression ``tau' = max(K_L(s) / K_L, K_R(s) / K_R)`` turns every
feasible path into a path of this class (each side's curvature divided by at least its own ratio), and
:func:`companion.planner._bound_start.fast_start_bound_m` takes the length function as a parameter.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from companion.planner.dubins import TWO_PI, tangent_goals_xy

FloatArray = NDArray[np.float64]

__all__ = ["arrival_angles", "periodic_minima", "side_lengths_to_circle", "side_radii_m", "side_word_lengths"]

#: arrival angles searched on either side of the start's bearing from the centre, rad (1e-6 to 0.5, log-spaced)
_NEAR_OFFSETS_RAD = np.logspace(-6.0, math.log10(0.5), 60)
#: the zoom's grid around a minimum, in half-widths (a constant: np.linspace costs some 10 us a call)
_ZOOM_OFFSETS = np.linspace(-1.0, 1.0, 21)
_ZOOM_OFFSETS.setflags(write=False)
#: an arc this close to a full turn is taken as empty, rad (rounding; the bound may only err low)
_ARC_EPS_RAD = 1e-9
#: the most elements :func:`_arcs` puts in one buffer (64 kB)
_FUSE_MAX_ELEMENTS = 8192
#: the two middle circles' sides of the line of centres (a constant: np.array costs a few us a call)
_SIDES = np.array([1.0, -1.0])
_SIDES.setflags(write=False)


def arrival_angles(starts_xy: FloatArray, centre_xy: FloatArray, n_sweep: int) -> FloatArray:
    """The arrival angles on the circle to try from each start (k, m), rad, in the internal x = east, y = north
    frame: a uniform sweep, and angles close to each start's own bearing from the centre (a start near the
    circle joins it within metres, in a basin of arrival angles far narrower than the sweep's step when the turn
    radius exceeds the circle's: the sweep alone then finds only a loop)."""
    bearing = np.arctan2(starts_xy[:, 1] - centre_xy[1], starts_xy[:, 0] - centre_xy[0])
    near = np.concatenate([-_NEAR_OFFSETS_RAD[::-1], [0.0], _NEAR_OFFSETS_RAD])
    uniform = np.linspace(0.0, TWO_PI, n_sweep, endpoint=False)
    angles = np.concatenate([np.broadcast_to(uniform, (len(bearing), n_sweep)), bearing[:, None] + near], axis=1)
    return np.sort(np.mod(angles, TWO_PI), axis=1)


def periodic_minima(values: FloatArray) -> NDArray[np.bool_]:
    """Where each row of ``values`` (k, m) is at most both its neighbours, the ends wrapping round: the
    comparisons with ``np.roll(values, +-1, axis=1)``, on shifted views instead of rolled copies (np.roll costs
    some 10 us a call, on rows of a few hundred values)."""
    after_prev = np.empty(values.shape, dtype=bool)  # at most the value before it
    np.less_equal(values[:, 1:], values[:, :-1], out=after_prev[:, 1:])
    np.less_equal(values[:, :1], values[:, -1:], out=after_prev[:, :1])
    before_next = np.empty(values.shape, dtype=bool)  # at most the value after it
    np.less_equal(values[:, :-1], values[:, 1:], out=before_next[:, :-1])
    np.less_equal(values[:, -1:], values[:, :1], out=before_next[:, -1:])
    return after_prev & before_next


def side_radii_m(v_min_mps: float, accel_body_y_mps2: tuple[float, float], r_min_m: float) -> tuple[float, float]:
    """``(r_L, r_R)``, m: the tightest left and right turn at any speed of at least ``v_min_mps``."""
    v2 = v_min_mps * v_min_mps
    return max(r_min_m, v2 / -accel_body_y_mps2[0]), max(r_min_m, v2 / accel_body_y_mps2[1])


def _arc(a: FloatArray) -> FloatArray:
    """An arc's angle in ``[0, 2 pi)``, rad; within 1e-9 rad of a full turn it counts as none (the rounding of
    an arc that is exactly empty; a bound may only err low). ``np.mod``, 2.5 times faster; in place on one
    temporary (the same operations on each element as ``max(b - 2 pi floor(b / 2 pi) - eps, 0)``, b = a + eps)."""
    if np.ndim(a) == 0:  # a scalar: the expression itself (the in-place steps need an array)
        c = a + _ARC_EPS_RAD
        return np.maximum(c - TWO_PI * np.floor(c * (1.0 / TWO_PI)) - _ARC_EPS_RAD, 0.0)
    b = a + _ARC_EPS_RAD
    turns = np.multiply(b, 1.0 / TWO_PI)
    np.floor(turns, out=turns)
    np.multiply(turns, TWO_PI, out=turns)  # 2 pi floor(..): multiplication commutes exactly
    np.subtract(b, turns, out=b)
    np.subtract(b, _ARC_EPS_RAD, out=b)
    return np.maximum(b, 0.0, out=b)


def _arcs(
    sense: float, shape: tuple[int, ...], *pairs: tuple[FloatArray | float, FloatArray | float]
) -> tuple[FloatArray, ...]:
    """:func:`_arc` of ``sense * (a - b)`` for each pair, broadcast to ``shape``. On a few hundred elements,
    where each numpy call's fixed cost is most of the time, the pairs share one buffer and one :func:`_arc` (a
    dozen calls fewer per word); on more than :data:`_FUSE_MAX_ELEMENTS` one buffer costs more than it saves
    (measured: twice the time on 25 000 elements, a fresh large allocation each call), and each pair has its own.
    The same bits either way: ``-1.0 * x`` is ``-x`` exactly (a NaN's sign aside, and NaN ends as inf anyway)."""
    size = len(pairs) * math.prod(shape)
    if size > _FUSE_MAX_ELEMENTS:
        return tuple(_arc(np.subtract(a, b) if sense > 0.0 else np.negative(np.subtract(a, b))) for a, b in pairs)
    buf = np.empty((len(pairs), *shape))
    for i, (a, b) in enumerate(pairs):
        np.subtract(a, b, out=buf[i, ...])  # a view even where buf[i] is a scalar
    if sense < 0.0:
        np.negative(buf, out=buf)
    return tuple(_arc(buf))


def side_start_centres(
    x0: FloatArray, y0: FloatArray, th0: float | FloatArray, r_l: float, r_r: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The start poses' left (ccw) and right (cw) turning centres ``(lx0, ly0, rx0, ry0)``, m (internal frame),
    as :func:`side_word_lengths` computes them: a search that calls it many times from the same starts passes
    them as ``start_centres`` and saves their eight numpy calls each time."""
    c0, s0 = np.cos(th0), np.sin(th0)
    # left (ccw) centres lie to the left of the heading, right (cw) ones to its right
    return x0 - r_l * s0, y0 + r_l * c0, x0 + r_r * s0, y0 - r_r * c0


def side_word_lengths(
    x0: FloatArray,
    y0: FloatArray,
    th0: float | FloatArray,
    x1: FloatArray,
    y1: FloatArray,
    th1: FloatArray,
    r_l: float,
    r_r: float,
    start_centres: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None,
) -> FloatArray:
    """Least length (m) of the six words with a radius per side between starts ``(x0, y0, th0)`` and goals
    ``(x1, y1, th1)`` (internal x = east, y = north, ccw angles; arrays broadcast together, a start heading per
    start or one for all); inf where none exists. The ``CCC`` words are tried with both middle circles.
    ``start_centres``: :func:`side_start_centres` of the starts, if already computed.

    Each word's arcs go through one :func:`_arcs` call (a sense of -1 as a negated difference: ``-1.0 * x`` and
    ``-x`` are the same bits)."""
    lx0, ly0, rx0, ry0 = side_start_centres(x0, y0, th0, r_l, r_r) if start_centres is None else start_centres
    c1, s1 = np.cos(th1), np.sin(th1)
    lx1, ly1 = x1 - r_l * s1, y1 + r_l * c1
    rx1, ry1 = x1 + r_r * s1, y1 - r_r * c1
    # The words are folded into one running minimum in the order LSL, L, RSR, R, LSR, RSL, LRL (both middle
    # circles), RLR. Where a word does not exist the minimum is left as it is (as np.minimum with inf would),
    # and a word that exists for no goal is not computed.
    out: FloatArray | None = None
    with np.errstate(invalid="ignore", divide="ignore"):
        # LSL and RSR: the outer tangent of two equal circles, parallel to the line of centres (the CCC words
        # below join the same two circles)
        same_side: list[tuple[FloatArray, FloatArray, FloatArray]] = []
        for ax, ay, bx, by, r, sense in ((lx0, ly0, lx1, ly1, r_l, 1.0), (rx0, ry0, rx1, ry1, r_r, -1.0)):
            dx, dy = bx - ax, by - ay
            centres_m = np.hypot(dx, dy)
            same_side.append((dx, dy, centres_m))
            psi = np.arctan2(dy, dx)
            first, last = _arcs(sense, psi.shape, (psi, th0), (th1, psi))  # psi: the broadcast shape
            arcs = first + last
            length = r * arcs + centres_m
            # the first word is the minimum so far: np.minimum(inf, x) is x (an array, to take the others in place)
            out = np.asarray(length) if out is None else np.minimum(out, length, out=out)
            # one circle: the single arc (the tangent's direction above is then rounding)
            same = centres_m <= 1e-9 * r
            if same.any():
                np.minimum(out, r * _arc(sense * (th1 - th0)), out=out, where=same)
        assert out is not None
        # LSR and RSL: the inner tangent; D = l e(psi) -/+ (r_L + r_R) e(psi + pi/2)
        rr = r_l + r_r
        rr2 = rr * rr
        for ax, ay, bx, by, r_a, r_b, sense in (
            (lx0, ly0, rx1, ry1, r_l, r_r, 1.0),
            (rx0, ry0, lx1, ly1, r_r, r_l, -1.0),
        ):
            dx, dy = bx - ax, by - ay
            d2 = dx * dx + dy * dy
            ok = d2 >= rr2
            if not ok.any():
                continue
            straight = np.sqrt(d2 - rr2)
            psi = np.arctan2(dy, dx) + sense * np.arctan2(rr, straight)
            first, last = _arcs(sense, psi.shape, (psi, th0), (psi, th1))
            length = r_a * first + straight + r_b * last
            np.minimum(out, length, out=out, where=ok)
        # LRL and RLR: a middle circle of the other side tangent to both end circles (two solutions)
        for (dx, dy, d), ax, ay, bx, by, r_o, r_m, sense in (
            (same_side[0], lx0, ly0, lx1, ly1, r_l, r_r, 1.0),
            (same_side[1], rx0, ry0, rx1, ry1, r_r, r_l, -1.0),
        ):
            ok = d <= 2.0 * (r_o + r_m)
            if not ok.any():  # the end circles too far apart for a middle circle: no CCC word anywhere
                continue
            h = np.sqrt((r_o + r_m) ** 2 - 0.25 * d * d)
            d_safe = np.maximum(d, 1e-300)
            ux, uy = dx / d_safe, dy / d_safe
            mid_x, mid_y = ax + 0.5 * dx, ay + 0.5 * dy
            # both middle circles at once, along a leading axis: the centre side * h off the midpoint, side = +-1
            # ((side h) u = side (h u) exactly), so every element is the same arithmetic as one circle at a time
            side = _SIDES.reshape((2,) + (1,) * np.ndim(h))
            mx = mid_x - side * (h * uy)
            my = mid_y + side * (h * ux)
            a12 = np.arctan2(my - ay, mx - ax)  # first centre to the middle one
            a23 = np.arctan2(by - my, bx - mx)  # middle centre to the last one
            psi1 = a12 + sense * math.pi / 2.0  # heading at the first tangency
            psi2 = a23 - sense * math.pi / 2.0  # heading at the second tangency
            first, middle, last = _arcs(sense, psi1.shape, (psi1, th0), (psi1, psi2), (th1, psi2))
            lengths = r_o * first + r_m * middle + r_o * last
            for length in lengths:  # the first middle circle, then the second
                np.minimum(out, length, out=out, where=ok)
    if not np.isfinite(out).all():  # only from non-finite inputs; as before, NaN -> inf and inf -> the largest float
        out = np.nan_to_num(out, nan=np.inf)
    return np.asarray(out, dtype=np.float64)


def _lengths(
    starts_xy: FloatArray, th0: float, centre_xy: FloatArray, radius_m: float, direction: str, r_l: float, r_r: float
) -> Callable[[FloatArray], FloatArray]:
    x0, y0 = starts_xy[:, 0, None], starts_xy[:, 1, None]
    start_centres = side_start_centres(x0, y0, th0, r_l, r_r)  # the same starts in every call

    def f(phi: FloatArray) -> FloatArray:  # phi (k, m) -> (k, m)
        gx, gy, th1 = tangent_goals_xy(centre_xy, radius_m, phi, direction)
        return side_word_lengths(x0, y0, th0, gx, gy, th1, r_l, r_r, start_centres)

    return f


def side_lengths_to_circle(
    starts_ne: FloatArray,
    heading_rad: float,
    centre_ne: FloatArray,
    radius_m: float,
    direction: str,
    r_left_m: float,
    r_right_m: float,
    *,
    n_sweep: int = 720,
) -> float:
    """The theorem's ``min(D_w, pi (r_L + r_R))`` (module docstring), least over the start positions
    ``starts_ne`` (k, 2, local NED) with one heading, arriving ``cw``/``ccw``, m."""
    starts_xy = np.asarray(starts_ne, dtype=float).reshape(-1, 2)[:, ::-1]
    centre_xy = np.asarray(centre_ne, dtype=float)[::-1]
    th0 = math.pi / 2.0 - heading_rad
    f = _lengths(starts_xy, th0, centre_xy, radius_m, direction, r_left_m, r_right_m)
    phi = arrival_angles(starts_xy, centre_xy, n_sweep)
    values = f(phi)
    is_min = periodic_minima(values)
    order = np.argsort(np.where(is_min, values, np.inf), axis=1)[:, :4]
    k = len(starts_xy)
    rows, cols = (
        np.arange(k)[:, None],
        np.arange(order.shape[1])[None, :],
    )  # np.take_along_axis's picks, by fancy indexing (a tenth of its per-call cost)
    centres = phi[rows, order]
    half = TWO_PI / n_sweep
    offsets = _ZOOM_OFFSETS
    best = float(values.min())
    for _ in range(9):
        grid = centres[:, :, None] + half * offsets[None, None, :]
        vals = f(grid.reshape(k, -1)).reshape(grid.shape)
        j = np.argmin(vals, axis=2)
        centres = grid[rows, cols, j]
        best = min(best, float(vals.min()))
        half *= 0.2
    return min(best, math.pi * (r_left_m + r_right_m))
