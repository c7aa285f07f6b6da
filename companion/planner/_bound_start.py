"""The lower bound for a vehicle that starts faster than v_min: the braking it needs before it can turn tightly.

Frame: local NED, horizontal plane; headings from north towards east; a positive curvature turns right (``cw``).

**The curvature a fast start allows.** Along any feasible path, parametrised by its arc length ``s``, the speed
obeys ``d(v^2)/ds = 2 a_x >= -2 |a_x,lo|``, so ``v(s)^2 >= V(s)^2 = max(v_min^2, v0^2 - 2 |a_x,lo| s)``, and its
curvature ``a_y / v^2`` lies in ``[-K_L(s), K_R(s)]`` with ``K_R(s) = min(1/r_min, a_y,hi / V(s)^2)`` (right, body
+y) and ``K_L(s) = min(1/r_min, |a_y,lo| / V(s)^2)``. Let ``K*(s) = max(K_L(s), K_R(s))``: it is non-decreasing
and reaches ``K_f = K*(s_b)``, the old bound's curvature ``1 / max(r_min, v_min^2 / max|a_y|)``, at the braking
distance ``s_b = max(0, v0^2 - v_min^2) / (2 |a_x,lo|)``.

**Theorem.** Let ``w(s) = 1 - K*(s) / K_f`` (zero beyond ``s_b``), ``W = int_0^s_b w``, and let ``U`` be the
set of vectors ``u = int_0^s_b w(s) e(theta(s)) ds`` over heading histories with ``theta(0) = theta0`` and
``-Theta_L(s) <= theta(s) - theta0 <= Theta_R(s)``, ``Theta_side(s) = int_0^s K_side`` (``e`` is the unit vector
of a heading). Every feasible transfer at least ``s_b`` long is at least ``W + min_{u in U} D_f(p0 + u, theta0)``
long, where ``D_f`` is the shortest path to the circle with curvature at most ``K_f``
(:func:`companion.planner.dubins.shortest_path_to_circle`).

*Proof* (a reparametrisation that compresses the slow-turning start). Take a feasible path of length ``L >= s_b``
with heading ``theta(s)``, ``|theta'| <= K*(s)``. Put ``tau(s) = int_0^s K*/K_f``: strictly increasing, with
``tau' <= 1`` and ``tau(L) = L - W``. The path ``g`` with heading ``theta(tau^-1(sigma))`` for ``sigma`` in
``[0, L - W]`` has curvature ``theta' / tau' = theta' K_f / K*``, at most ``K_f`` in size. Started at
``p0 + u``, ``u = int_0^L (1 - tau') e(theta) ds`` (in ``U``: ``1 - tau' = w`` and the heading bounds hold), its
end point is ``p0 + u + int_0^L tau' e(theta) ds = p0 + int_0^L e(theta) ds``: the feasible path's end point,
with the same end heading, so a pose tangent to the circle. So ``g`` is a curvature-``K_f`` path of length
``L - W`` from ``(p0 + u, theta0)`` to the target: ``L - W >= D_f(p0 + u, theta0)``. QED.

**A transfer shorter than s_b.** On ``[0, L]`` the curvature is at most ``K*(L)``, so ``L >= D(1/K*(l))`` for
any ``l >= L`` (the shortest path to the circle at radius ``1/K*(l)``). Over a grid ``l_0 = 0 < ... < l_n = s_b``
a transfer with ``L`` in ``[l_j, l_j+1)`` is at least ``max(l_j, D(1/K*(l_j+1)))`` long, and none exists there if
``D(1/K*(l_j+1)) > l_j+1``. The bound is the least of these and of ``max(s_b, W + min_U D_f)``, and never less
than the old bound ``D_f(p0, theta0)`` (which holds for every path).

The grid's radii are capped at the circle's radius: a path that cannot follow the circle touches it tangentially
only at isolated arrival points, which no sweep of arrival angles finds (it returns a loop instead, far too
long for a bound); allowing a tighter turn is a relaxation, so the capped value is still a bound.

**What is computed, and how.** ``W`` is a lower Riemann sum of the non-increasing ``w`` (never above the true
``W``). ``U`` is enclosed in a rectangle in the start's frame: forward ``f`` in ``[int w cos(min(pi,
max Theta)), W]``, to the right ``y`` in ``[-int w sin(min(pi/2, Theta_L)), int w sin(min(pi/2, Theta_R))]``,
each integral bounded outwards by Riemann sums of its monotone factors. ``min_U D_f`` is taken over a grid of
that rectangle (edges included) with :func:`min_length_to_circle`, which, like the old bound, minimises over the
arrival point by a dense sweep and refinement of the best local minima; the minimum over the rectangle is
numerical in the same sense (the rectangle is a few metres across, some tens for a start near 2 v_min; on the
bench's three random sets a grid 15 times finer changed none of the 54 bounds with ``W > 0``). With
``v0 <= v_min``, or where ``K*`` is ``K_f`` from the start (the turn radius limit binds even at v0), ``W = 0``
and the bound is the old one: the thesis' set (a start at v_min) is unchanged.

**Per side.** Where the radii at v_min differ, ``tau' = max(K_L(s) / K_L(s_b), K_R(s) / K_R(s_b))`` (also
non-decreasing, so ``w`` stays non-increasing and the rectangle's sums stay outward) makes ``g``'s curvature on
either side at most that side's own v_min value (``|theta'| / tau' <= K_side(s) / (K_side(s) / K_side(s_b))``),
so ``D_f`` becomes the per-side bound of :mod:`companion.planner._bound_side`; the proof is otherwise the same.

**Not covered here.** A box asymmetric only at the start speed (say the right side at ``r_min`` from the first
metre, the left limited by the box until s_b): ``tau'`` is then 1 on the right side's account, ``W = 0``, and the
compression does not see that the left side turns less tightly early on (a compression that depends on which way
the path turns has no fixed ``W``: a path that does not turn the weak way early loses nothing). The reachable-set
bound of :mod:`companion.planner._bound_reach` covers that case; :func:`fast_start_bound_m` takes it as
``long_bound_m``, another bound for the transfers at least s_b long, and uses the larger of the two with the
short-transfer grid above.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from companion.dynamics import VehicleLimits
from companion.planner._bound_side import arrival_angles, periodic_minima, side_lengths_to_circle
from companion.planner.dubins import TWO_PI, least_word_lengths, tangent_goals_xy

FloatArray = NDArray[np.float64]

__all__ = ["braking_distance_m", "compression", "fast_start_bound_m", "min_length_to_circle"]

#: the zoom's grid around a minimum, in half-widths (a constant: np.linspace costs some 10 us a call)
_ZOOM_OFFSETS = np.linspace(-1.0, 1.0, 21)
_ZOOM_OFFSETS.setflags(write=False)
#: Riemann-sum bins over the braking distance (more bins: a bound closer to the exact integrals).
_BINS = 400
#: grid of the rectangle that encloses ``U`` (forward x lateral points)
_GRID = (3, 5)
#: grid of the lengths below s_b for the short-transfer case
_SHORT_BINS = 8


def braking_distance_m(limits: VehicleLimits, v0_mps: float) -> float:
    """Arc length over which a start at ``v0_mps`` may still be faster than v_min, m (module docstring)."""
    return max(0.0, v0_mps**2 - limits.v_min_mps**2) / (2.0 * -limits.accel_body_x_mps2[0])


def _curvatures(limits: VehicleLimits, v0_mps: float, s_m: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``(K_L(s), K_R(s))``, 1/m: the tightest left and right curvature at arc length ``s_m``."""
    v2 = np.maximum(limits.v_min_mps**2, v0_mps**2 - 2.0 * -limits.accel_body_x_mps2[0] * s_m)
    k_turn = 1.0 / limits.r_min_m if limits.r_min_m > 0.0 else math.inf
    return np.minimum(k_turn, -limits.accel_body_y_mps2[0] / v2), np.minimum(k_turn, limits.accel_body_y_mps2[1] / v2)


def compression(
    limits: VehicleLimits, v0_mps: float, *, per_side: bool = False
) -> tuple[float, tuple[float, float], tuple[float, float]]:
    """The theorem's ``W`` (a lower bound of it) and the rectangle enclosing ``U``, in the start's frame.

    Returns ``(W_m, (forward_lo_m, forward_hi_m), (right_lo_m, right_hi_m))``; all zero when the start turns as
    tightly as it ever will. ``per_side``: compress by ``max(K_L(s) / K_L(s_b), K_R(s) / K_R(s_b))`` instead of
    ``K*(s) / K_f``, so that the compressed path keeps each side's own curvature at v_min
    (:mod:`companion.planner._bound_side`).
    """
    s_b = braking_distance_m(limits, v0_mps)
    zero = (0.0, (0.0, 0.0), (0.0, 0.0))
    if s_b <= 0.0:
        return zero
    s = np.linspace(0.0, s_b, _BINS + 1)
    ds = s_b / _BINS
    k_l, k_r = _curvatures(limits, v0_mps, s)
    if per_side:  # each side's own ratio; both are non-decreasing, so their maximum is too
        ratio = np.maximum(k_l / float(k_l[-1]), k_r / float(k_r[-1]))
    else:
        k_star = np.maximum(k_l, k_r)
        ratio = k_star / float(k_star[-1])
    w = np.clip(1.0 - ratio, 0.0, 1.0)  # non-increasing
    if w[0] <= 0.0:
        return zero
    w_lo, w_hi = w[1:], w[:-1]  # the least and the most of w over each bin
    # heading bounds reached by the end of each bin (upper sums of non-decreasing curvatures)
    th_l = np.minimum(np.cumsum(k_l[1:]) * ds, math.pi)
    th_r = np.minimum(np.cumsum(k_r[1:]) * ds, math.pi)
    big = np.maximum(th_l, th_r)
    cos_lo = np.cos(big)
    forward_lo = float(np.sum(np.where(cos_lo >= 0.0, w_lo, w_hi) * cos_lo) * ds)
    right_hi = float(np.sum(w_hi * np.sin(np.minimum(th_r, math.pi / 2.0))) * ds)
    left_hi = float(np.sum(w_hi * np.sin(np.minimum(th_l, math.pi / 2.0))) * ds)
    return float(np.sum(w_lo) * ds), (forward_lo, float(np.sum(w_hi) * ds)), (-left_hi, right_hi)


def _lengths(
    starts_xy: FloatArray, th0: float, centre_xy: FloatArray, radius_m: float, direction: str, r: float, phi: FloatArray
) -> FloatArray:
    """Shortest word length (m) from each start (k, 2) to the tangent pose at each arrival angle ``phi`` ((m,)
    or (k, m)): array (k, m) (internal x = east, y = north frame; inf where no word exists)."""
    gx, gy, th1 = tangent_goals_xy(centre_xy, radius_m, phi, direction)
    dx = gx - starts_xy[:, 0, None]
    dy = gy - starts_xy[:, 1, None]
    ang = np.arctan2(dy, dx)
    least = least_word_lengths(np.mod(th0 - ang, TWO_PI), np.mod(th1 - ang, TWO_PI), np.hypot(dx, dy) / r)
    return np.asarray(r * least, dtype=np.float64)


def min_length_to_circle(
    starts_ne: FloatArray,
    heading_rad: float,
    centre_ne: FloatArray,
    radius_m: float,
    direction: str,
    turn_radius_m: float,
    *,
    n_sweep: int = 720,
) -> float:
    """Least, over the start positions ``starts_ne`` (k, 2, local NED) with one heading, of the shortest
    curvature-bounded path to a tangent pose on the circle in ``direction`` (``cw``/``ccw``), m.

    The arrival angle is swept densely and the best four local minima of each start refined by zooming, as in
    :func:`companion.planner.dubins.shortest_path_to_circle`; the sweep also samples, log-spaced, the arrival
    angles next to each start's bearing from the centre, where a start close to the circle joins it in a basin
    narrower than the sweep's step (that function, with 720 points alone, returns a loop there).
    """
    starts_xy = np.asarray(starts_ne, dtype=float)[:, ::-1]
    centre_xy = np.asarray(centre_ne, dtype=float)[::-1]
    th0 = math.pi / 2.0 - heading_rad
    phi = arrival_angles(starts_xy, centre_xy, n_sweep)
    values = _lengths(starts_xy, th0, centre_xy, radius_m, direction, turn_radius_m, phi)  # (k, m)
    is_min = periodic_minima(values)
    order = np.argsort(np.where(is_min, values, np.inf), axis=1)[:, :4]
    k = len(starts_xy)
    rows, cols = (
        np.arange(k)[:, None],
        np.arange(order.shape[1])[None, :],
    )  # np.take_along_axis's picks, by fancy indexing (a tenth of its per-call cost)
    centres = phi[rows, order]  # (k, 4)
    half = TWO_PI / n_sweep
    offsets = _ZOOM_OFFSETS
    best = np.full(k, np.inf)
    for _ in range(9):
        grid = centres[:, :, None] + half * offsets[None, None, :]  # (k, 4, 21)
        vals = _lengths(starts_xy, th0, centre_xy, radius_m, direction, turn_radius_m, grid.reshape(k, -1))
        vals = vals.reshape(grid.shape)
        j = np.argmin(vals, axis=2)
        centres = grid[rows, cols, j]
        best = np.minimum(best, vals.min(axis=(1, 2)))
        half *= 0.2
    return float(min(best.min(), values.min()))


def fast_start_bound_m(
    limits: VehicleLimits,
    start_ne: FloatArray,
    v0_mps: float,
    heading_rad: float,
    centre_ne: FloatArray,
    radius_m: float,
    direction: str,
    old_bound_m: float,
    *,
    side_radii_m: tuple[float, float] | None = None,
    long_bound_m: float = 0.0,
    compress: bool = True,
) -> float:
    """The fast-start bound (module docstring) for one arrival direction, never below ``old_bound_m`` (a bound
    that holds for every path, e.g. the curvature-``K_f`` shortest path from the start itself), m.

    ``side_radii_m``: ``(r_L, r_R)`` at v_min when they differ: the compression is per side and the compressed
    path is bounded by the per-side words (:mod:`companion.planner._bound_side`) instead of radius ``1/K_f``.
    ``long_bound_m``: another proven bound for the transfers at least s_b long (the reachable-set bound,
    :mod:`companion.planner._bound_reach`); the larger one bounds them. ``compress=False`` leaves the compression
    out (the caller has a bound that is nearly always at least as high, and the compression's grid search costs
    as much again).
    """
    w_m, (f_lo, f_hi), (y_lo, y_hi) = compression(limits, v0_mps, per_side=side_radii_m is not None)
    if not compress:
        w_m = 0.0
    s_b = braking_distance_m(limits, v0_mps)
    if s_b <= 0.0 or (w_m <= 0.0 and long_bound_m <= old_bound_m):
        return old_bound_m
    long_m = max(s_b, long_bound_m)
    if w_m > 0.0:
        long_m = max(
            long_m,
            w_m
            + _compressed_m(
                limits,
                v0_mps,
                start_ne,
                heading_rad,
                centre_ne,
                radius_m,
                direction,
                s_b,
                (f_lo, f_hi),
                (y_lo, y_hi),
                side_radii_m,
            ),
        )
    return _with_short_transfers(
        limits, v0_mps, start_ne, heading_rad, centre_ne, radius_m, direction, s_b, old_bound_m, long_m
    )


def _compressed_m(
    limits: VehicleLimits,
    v0_mps: float,
    start_ne: FloatArray,
    heading_rad: float,
    centre_ne: FloatArray,
    radius_m: float,
    direction: str,
    s_b: float,
    forward_m: tuple[float, float],
    right_m: tuple[float, float],
    side_radii_m: tuple[float, float] | None,
) -> float:
    """The theorem's ``min_U D_f`` over a grid of the rectangle enclosing ``U`` (module docstring), m."""
    f_lo, f_hi = forward_m
    y_lo, y_hi = right_m
    k_l, k_r = _curvatures(limits, v0_mps, np.array([s_b]))
    r_f = 1.0 / max(float(k_l[0]), float(k_r[0]))
    e0 = np.array([math.cos(heading_rad), math.sin(heading_rad)])
    n0 = np.array([-math.sin(heading_rad), math.cos(heading_rad)])  # to the right (NED)
    ff, yy = np.meshgrid(np.linspace(f_lo, f_hi, _GRID[0]), np.linspace(y_lo, y_hi, _GRID[1]))
    starts = np.asarray(start_ne, dtype=float) + ff.ravel()[:, None] * e0 + yy.ravel()[:, None] * n0
    if side_radii_m is None:
        compressed_m = min_length_to_circle(starts, heading_rad, centre_ne, radius_m, direction, r_f)
    else:
        compressed_m = side_lengths_to_circle(starts, heading_rad, centre_ne, radius_m, direction, *side_radii_m)
    return compressed_m


def _with_short_transfers(
    limits: VehicleLimits,
    v0_mps: float,
    start_ne: FloatArray,
    heading_rad: float,
    centre_ne: FloatArray,
    radius_m: float,
    direction: str,
    s_b: float,
    old_bound_m: float,
    long_m: float,
) -> float:
    """The bound from ``long_m`` (for the transfers at least ``s_b`` long) and the short-transfer grid (module
    docstring), never below ``old_bound_m``, m."""
    if old_bound_m >= s_b or long_m <= old_bound_m:
        return max(old_bound_m, long_m)  # no transfer is shorter than s_b, or nothing to gain over the old bound
    # a transfer shorter than s_b: on [l_j, l_j+1) its curvature is at most K*(l_j+1)
    short_m = math.inf
    edges = np.linspace(0.0, s_b, _SHORT_BINS + 1)
    k_l, k_r = _curvatures(limits, v0_mps, edges)
    one = np.asarray(start_ne, dtype=float)[None, :]
    for j in range(_SHORT_BINS):
        # no wider than the circle: a path that cannot follow the circle joins it only at isolated points, which
        # a sweep of arrival angles misses (it would return a loop); a tighter radius is a relaxation
        r_j = min(1.0 / max(float(k_l[j + 1]), float(k_r[j + 1])), radius_m)
        d_j = min_length_to_circle(one, heading_rad, centre_ne, radius_m, direction, r_j)
        if d_j <= edges[j + 1]:
            short_m = max(float(edges[j]), d_j)
            break
    return max(old_bound_m, min(long_m, short_m))
