"""The warm path of a vehicle whose lateral box is tighter on one side: the shortest path with a radius per side.

Frame: local NED, horizontal plane, headings from north towards east; internally (as in
:mod:`companion.planner.dubins`) ``x = east, y = north`` with angles counter-clockwise from east, where a left
(``L``, ccw) arc has radius ``r_L`` and a right (``R``, cw) arc ``r_R``.

A fixed-wing with ``r_L != r_R`` at v_min (:func:`companion.planner._bound_side.side_radii_m`) cannot fly the
symmetric warm path, which turns at the tighter radius both ways: its weak-side arcs would need more lateral
acceleration than the box has at any speed, and the shooting solves warm-started from it came out infeasible
until the final time was long enough for the solver to find another shape (random-3-83: ten infeasible solves,
549 ms of 687). :func:`side_path_to_circle` is the shortest of the six words with a radius per side (the words of
:mod:`companion.planner._bound_side`'s theorem) to a tangent pose on the circle, found by the same sweep of the
arrival angle and zooming refinement as :func:`companion.planner.dubins.shortest_path_to_circle`: a path the
vehicle can fly at v_min, and as long as the per-side bound from the start (so it still bounds every plan that
arrives in its direction, which the search's dominance test relies on).
"""

from __future__ import annotations

import math
from typing import cast

import numpy as np
from numpy.typing import NDArray

from companion.planner.dubins import (
    TWO_PI,
    DubinsPath,
    DubinsSegment,
    DubinsToCircle,
    SegmentKind,
    tangent_goals_xy,
)

FloatArray = NDArray[np.float64]

__all__ = ["side_path_to_circle"]


def _arc(a: FloatArray) -> FloatArray:
    """An arc's angle in ``[0, 2 pi)``, rad (within 1e-9 rad of a full turn: none)."""
    return np.maximum(np.mod(a + 1e-9, TWO_PI) - 1e-9, 0.0)


def _words(
    x0: float, y0: float, th0: float, x1: FloatArray, y1: FloatArray, th1: FloatArray, r_l: float, r_r: float
) -> list[tuple[str, tuple[FloatArray, FloatArray, FloatArray]]]:
    """Each word's three segment lengths (m; NaN or inf where it does not exist) to the goals ``(x1, y1, th1)``
    (arrays of one shape): ``[(word, (first, middle, last))]``, the ``CCC`` words once per middle circle."""
    c0, s0 = math.cos(th0), math.sin(th0)
    c1, s1 = np.cos(th1), np.sin(th1)
    lx0, ly0, rx0, ry0 = x0 - r_l * s0, y0 + r_l * c0, x0 + r_r * s0, y0 - r_r * c0
    lx1, ly1, rx1, ry1 = x1 - r_l * s1, y1 + r_l * c1, x1 + r_r * s1, y1 - r_r * c1
    out: list[tuple[str, tuple[FloatArray, FloatArray, FloatArray]]] = []
    # LSL, RSR: the outer tangent of two equal circles
    for word, ax, ay, bx, by, r, sense in (
        ("LSL", lx0, ly0, lx1, ly1, r_l, 1.0),
        ("RSR", rx0, ry0, rx1, ry1, r_r, -1.0),
    ):
        dx, dy = bx - ax, by - ay
        psi = np.arctan2(dy, dx)
        out.append((word, (r * _arc(sense * (psi - th0)), np.hypot(dx, dy), r * _arc(sense * (th1 - psi)))))
    # LSR, RSL: the inner tangent
    rr = r_l + r_r
    for word, ax, ay, bx, by, r_a, r_b, sense in (
        ("LSR", lx0, ly0, rx1, ry1, r_l, r_r, 1.0),
        ("RSL", rx0, ry0, lx1, ly1, r_r, r_l, -1.0),
    ):
        dx, dy = bx - ax, by - ay
        straight = np.sqrt(np.where(dx * dx + dy * dy >= rr * rr, dx * dx + dy * dy - rr * rr, np.nan))
        psi = np.arctan2(dy, dx) + sense * np.arctan2(rr, straight)
        out.append((word, (r_a * _arc(sense * (psi - th0)), straight, r_b * _arc(sense * (psi - th1)))))
    # LRL, RLR: a middle circle of the other side tangent to both end circles
    for word, ax, ay, bx, by, r_o, r_m, sense in (
        ("LRL", lx0, ly0, lx1, ly1, r_l, r_r, 1.0),
        ("RLR", rx0, ry0, rx1, ry1, r_r, r_l, -1.0),
    ):
        dx, dy = bx - ax, by - ay
        d = np.hypot(dx, dy)
        h = np.sqrt(np.where(d <= 2.0 * (r_o + r_m), (r_o + r_m) ** 2 - 0.25 * d * d, np.nan))
        ux, uy = dx / np.maximum(d, 1e-300), dy / np.maximum(d, 1e-300)
        for side in (1.0, -1.0):
            mx, my = ax + 0.5 * dx - side * h * uy, ay + 0.5 * dy + side * h * ux
            psi1 = np.arctan2(my - ay, mx - ax) + sense * math.pi / 2.0
            psi2 = np.arctan2(by - my, bx - mx) - sense * math.pi / 2.0
            segs = (
                r_o * _arc(sense * (psi1 - th0)),
                r_m * _arc(sense * (psi1 - psi2)),
                r_o * _arc(sense * (th1 - psi2)),
            )
            out.append((word, segs))
    return out


def _best(
    x0: float,
    y0: float,
    th0: float,
    centre_xy: FloatArray,
    radius_m: float,
    direction: str,
    phi: FloatArray,
    r_l: float,
    r_r: float,
) -> tuple[FloatArray, list[tuple[str, tuple[FloatArray, FloatArray, FloatArray]]]]:
    """The least word length at each arrival angle ``phi`` (inf where none exists), and every word's segments."""
    gx, gy, th1 = tangent_goals_xy(centre_xy, radius_m, phi, direction)
    with np.errstate(invalid="ignore"):
        words = _words(x0, y0, th0, gx, gy, th1, r_l, r_r)
    totals = np.stack([np.nan_to_num(a + b + c, nan=np.inf) for _, (a, b, c) in words])
    return totals.min(axis=0), words


def side_path_to_circle(
    start_ne: FloatArray,
    heading_rad: float,
    centre_ne: FloatArray,
    radius_m: float,
    direction: str,
    r_left_m: float,
    r_right_m: float,
    *,
    n_sweep: int = 720,
) -> DubinsToCircle:
    """The shortest path with left arcs of ``r_left_m`` and right arcs of ``r_right_m`` from the start pose (local
    NED) to a pose tangent to the circle in ``direction`` (``cw``/``ccw``), over every arrival point (module
    docstring)."""
    x0, y0 = float(start_ne[1]), float(start_ne[0])
    centre_xy = np.array([float(centre_ne[1]), float(centre_ne[0])])
    th0 = math.pi / 2.0 - heading_rad
    phi = np.linspace(0.0, TWO_PI, n_sweep, endpoint=False)
    values, _ = _best(x0, y0, th0, centre_xy, radius_m, direction, phi, r_left_m, r_right_m)
    is_min = (values <= np.roll(values, 1)) & (values <= np.roll(values, -1))
    centres = phi[np.argsort(np.where(is_min, values, np.inf))[:4]]
    half = TWO_PI / n_sweep
    best_phi, best_len = float(phi[np.argmin(values)]), float(values.min())
    for _ in range(9):
        grid = (centres[:, None] + half * np.linspace(-1.0, 1.0, 21)[None, :]).ravel()
        vals, _ = _best(x0, y0, th0, centre_xy, radius_m, direction, grid, r_left_m, r_right_m)
        vals = vals.reshape(len(centres), -1)
        centres = grid.reshape(len(centres), -1)[np.arange(len(centres)), np.argmin(vals, axis=1)]
        if float(vals.min()) < best_len:
            best_len, best_phi = float(vals.min()), float(grid[np.argmin(vals)])
        half *= 0.2
    _, words = _best(x0, y0, th0, centre_xy, radius_m, direction, np.array([best_phi]), r_left_m, r_right_m)
    word, segs = min(words, key=lambda w: float(np.nan_to_num(sum(s[0] for s in w[1]), nan=np.inf)))
    kinds = cast(tuple[SegmentKind, ...], tuple(word))
    segments = tuple(DubinsSegment(k, float(s[0])) for k, s in zip(kinds, segs, strict=True) if float(s[0]) > 0.0)
    path = DubinsPath(
        (float(start_ne[0]), float(start_ne[1])), heading_rad, r_left_m, segments, right_radius_m=r_right_m
    )
    arrival = float(np.mod(math.pi / 2.0 - best_phi, TWO_PI))
    return DubinsToCircle(path=path, arrival_direction=direction, arrival_angle_rad=arrival)  # type: ignore[arg-type]
